//! The report as JSON and the calibrated file's metadata.

use super::Report;
use crate::calfile::CalibrationFile;
use crate::params::PARAM_NAMES;
use serde_json::{json, Map, Value};
use std::time::{SystemTime, UNIX_EPOCH};

/// A float as JSON; NaN and infinities (not representable) become `null`.
fn num(x: f64) -> Value {
    serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number)
}

fn params_json(p: &crate::params::Params) -> Value {
    let mut m = Map::new();
    for (n, v) in PARAM_NAMES.iter().zip(p.0.iter()) {
        m.insert((*n).to_string(), num(*v));
    }
    Value::Object(m)
}

pub(crate) fn report_json(r: &Report) -> Value {
    let id = &r.identifiability;
    let mut j = base_json(r, id);
    if let Some(obj) = j.as_object_mut() {
        if let Some(reg) = &r.registration {
            let q = reg.rotation.quaternion();
            obj.insert(
                "registration".into(),
                json!({
                    "frame_id": reg.frame_id,
                    "translation": [num(reg.translation.x), num(reg.translation.y), num(reg.translation.z)],
                    "rotation": [num(q.i), num(q.j), num(q.k), num(q.w)],
                }),
            );
        }
        if !r.kinds.is_empty() {
            obj.insert(
                "kinds".into(),
                r.kinds
                    .iter()
                    .map(|k| {
                        json!({
                            "kind": k.kind.name(),
                            "count": k.count,
                            "sigma": num(k.sigma),
                            "sigma_estimated": k.sigma_estimated,
                            "rms_before": num(k.rms_before),
                            "rms_after": num(k.rms_after),
                        })
                    })
                    .collect::<Vec<_>>()
                    .into(),
            );
        }
        if !r.seats.is_empty() {
            obj.insert(
                "seats".into(),
                r.seats
                    .iter()
                    .map(|(l, p)| json!({"seat": l, "position": [num(p.x), num(p.y), num(p.z)]}))
                    .collect::<Vec<_>>()
                    .into(),
            );
        }
        if let Some(v) = &r.volume {
            obj.insert(
                "volume_uncertainty".into(),
                json!({"poses": v.poses, "rms": num(v.rms), "max": num(v.max)}),
            );
        }
    }
    j
}

fn base_json(r: &Report, id: &super::Identifiability) -> Value {
    json!({
        "method": r.method.name(),
        "seed": r.seed,
        "points_total": r.points_total,
        "points_used": r.points_used,
        "rms_before": num(r.rms_before),
        "rms_after": num(r.rms_after),
        "rms_validation": num(r.rms_validation),
        "folds": r.folds,
        "iterations": r.iterations,
        "generations": r.generations,
        "evaluations": r.evaluations,
        "total_evaluations": r.total_evaluations,
        "elapsed_s": num(r.elapsed_s),
        "converged": r.converged,
        "prior_weight": num(r.prior_weight),
        "unidentifiable": r.unidentifiable,
        "unidentifiable_not_held": r.not_held,
        "null_directions": id.null_directions.iter().map(|d| json!({
            "name": d.name,
            "terms": d.terms.iter().map(|(n, c)| json!({"parameter": n, "coefficient": num(*c)})).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
        "rank": id.rank,
        "condition_number": num(id.condition_number),
        "smallest_singular_value": num(id.smallest_singular_value),
        "singular_values": id.singular_values.iter().map(|v| num(*v)).collect::<Vec<_>>(),
        "outliers": r.outliers,
        "outliers_excluded": r.outliers_excluded,
        "residuals_before": r.residuals_before.iter().map(|v| num(*v)).collect::<Vec<_>>(),
        "residuals_after": r.residuals_after.iter().map(|v| num(*v)).collect::<Vec<_>>(),
        "history": r.history.iter().map(|h| json!({"step": h.step, "evaluations": h.evaluations, "rms": num(h.rms)})).collect::<Vec<_>>(),
        "parameters": params_json(&r.params),
    })
}

/// Days since 1970-01-01 to (year, month, day), proleptic Gregorian (H. Hinnant's
/// civil_from_days).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (if m <= 2 { y + 1 } else { y }, m, d)
}

/// The current time as RFC 3339 UTC, to the second.
pub(crate) fn now_rfc3339() -> String {
    let secs = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() as i64);
    let (y, mo, d) = civil_from_days(secs.div_euclid(86_400));
    let s = secs.rem_euclid(86_400);
    format!(
        "{y:04}-{mo:02}-{d:02}T{:02}:{:02}:{:02}Z",
        s / 3600,
        (s / 60) % 60,
        s % 60
    )
}

pub(crate) fn calibration_file(r: &Report, nominal: &CalibrationFile) -> CalibrationFile {
    use serde_norway::{Mapping, Value as Y};
    let mut cal = nominal.clone();
    cal.params = r.params;
    let f = |x: f64| {
        if x.is_finite() {
            Y::Number(x.into())
        } else {
            Y::Null
        }
    };
    let mut m = Mapping::new();
    let mut put = |k: &str, v: Y| {
        m.insert(Y::String(k.into()), v);
    };
    put("method", Y::String(r.method.name().into()));
    put("seed", Y::Number(r.seed.into()));
    put("when", Y::String(now_rfc3339()));
    put("points_total", Y::Number((r.points_total as u64).into()));
    put("points_used", Y::Number((r.points_used as u64).into()));
    put("rms_before_m", f(r.rms_before));
    put("rms_after_m", f(r.rms_after));
    put("rms_validation_m", f(r.rms_validation));
    put("folds", Y::Number((r.folds as u64).into()));
    put(
        "outliers",
        Y::Sequence(
            r.outliers
                .iter()
                .map(|&i| Y::Number((i as u64).into()))
                .collect(),
        ),
    );
    put(
        "unidentifiable_held_at_nominal",
        Y::Sequence(
            r.unidentifiable
                .iter()
                .filter(|s| !r.not_held.contains(s))
                .map(|s| Y::String(s.clone()))
                .collect(),
        ),
    );
    if !r.not_held.is_empty() {
        put(
            "unidentifiable_not_held",
            Y::Sequence(r.not_held.iter().map(|s| Y::String(s.clone())).collect()),
        );
    }
    put("evaluations", Y::Number(r.total_evaluations.into()));
    put("elapsed_s", f(r.elapsed_s));
    if !r.kinds.is_empty() {
        put(
            "kinds",
            Y::Sequence(
                r.kinds
                    .iter()
                    .map(|k| {
                        let mut e = Mapping::new();
                        e.insert("kind".into(), Y::String(k.kind.name().into()));
                        e.insert("count".into(), Y::Number((k.count as u64).into()));
                        e.insert("sigma_m".into(), f(k.sigma));
                        e.insert("sigma_estimated".into(), Y::Bool(k.sigma_estimated));
                        e.insert("rms_after_m".into(), f(k.rms_after));
                        Y::Mapping(e)
                    })
                    .collect(),
            ),
        );
    }
    if let Some(v) = &r.volume {
        put("volume_sigma_rms_m", f(v.rms));
        put("volume_sigma_max_m", f(v.max));
    }
    cal.metadata.insert("calibration".into(), Y::Mapping(m));
    // A calibration from control points in the base frame has no registration: an old one
    // from the nominal file would not belong to the result.
    cal.metadata.remove("registration");
    if let Some(reg) = &r.registration {
        cal.metadata.insert("registration".into(), reg.to_yaml());
    }
    cal.metadata.remove("covariance");
    if let Some(c) = &r.covariance {
        cal.metadata.insert("covariance".into(), c.to_yaml());
    }
    cal
}

#[cfg(test)]
mod tests {
    #[test]
    fn civil_dates() {
        assert_eq!(super::civil_from_days(0), (1970, 1, 1));
        assert_eq!(super::civil_from_days(19_723), (2024, 1, 1));
        assert_eq!(super::civil_from_days(11_016), (2000, 2, 29));
    }
}
