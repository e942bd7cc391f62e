//! The enclave's documents as this module reads them: S/MIME signed XML (governance,
//! permissions) parsed into a small element tree, the rules that decide a domain, and XML
//! Schema dates.

use super::Problem;
use std::path::Path;
use std::time::{Duration, SystemTime, UNIX_EPOCH};
use x509_cert::der::DateTime;

pub(super) fn read_signed_xml(dir: &Path, file: &str) -> Result<Element, Problem> {
    let path = dir.join(file);
    let bad = |why: String| Problem::Invalid(format!("{}: {why}", path.display()));
    let bytes = std::fs::read(&path).map_err(|e| bad(e.to_string()))?;
    let text = String::from_utf8_lossy(&bytes);
    let body = smime_content(&text).ok_or_else(|| {
        bad("not an S/MIME signed document (multipart/signed, what sros2 writes)".into())
    })?;
    parse_xml(body).map_err(|e| bad(format!("the signed XML is malformed: {e}")))
}

/// The signed content of an S/MIME `multipart/signed` document: the first part's body.
pub(super) fn smime_content(text: &str) -> Option<&str> {
    let header_end = find_blank_line(text)?;
    let headers = &text[..header_end];
    let lower = headers.to_ascii_lowercase();
    let at = lower.find("boundary=")? + "boundary=".len();
    let rest = &headers[at..];
    let boundary = if let Some(q) = rest.strip_prefix('"') {
        &q[..q.find('"')?]
    } else {
        rest.split(|c: char| c == ';' || c.is_whitespace()).next()?
    };
    let delimiter = format!("--{boundary}");
    let body = &text[header_end..];
    let first = body.find(&delimiter)? + delimiter.len();
    let part = &body[first..];
    let end = part.find(&delimiter)?;
    let part = part[..end].trim_start_matches(['\r', '\n']);
    let content_start = find_blank_line(part)?;
    Some(part[content_start..].trim_end_matches(['\r', '\n']))
}

/// The index just after the first empty line (the end of MIME headers).
pub(super) fn find_blank_line(s: &str) -> Option<usize> {
    [("\r\n\r\n", 4), ("\n\n", 2)]
        .iter()
        .filter_map(|(p, n)| s.find(p).map(|i| i + n))
        .min()
}

/// A minimal XML element tree (names without namespace prefixes).
#[derive(Debug, Default)]
pub(super) struct Element {
    pub(super) name: String,
    pub(super) text: String,
    pub(super) children: Vec<Element>,
}

impl Element {
    pub(super) fn children_named<'a>(
        &'a self,
        name: &'a str,
    ) -> impl Iterator<Item = &'a Element> + 'a {
        self.children.iter().filter(move |c| c.name == name)
    }
    pub(super) fn path(&self, names: &[&str]) -> Option<&Element> {
        let mut e = self;
        for n in names {
            e = e.children.iter().find(|c| c.name == *n)?;
        }
        Some(e)
    }
    pub(super) fn path_text(&self, names: &[&str]) -> Option<&str> {
        self.path(names).map(|e| e.text.trim())
    }
    pub(super) fn child_text(&self, name: &str) -> Option<&str> {
        self.path_text(&[name])
    }
}

pub(super) fn parse_xml(text: &str) -> std::result::Result<Element, String> {
    use xml::reader::{EventReader, XmlEvent};
    let mut stack = vec![Element::default()];
    for ev in EventReader::from_str(text) {
        match ev.map_err(|e| e.to_string())? {
            XmlEvent::StartElement { name, .. } => stack.push(Element {
                name: name.local_name,
                ..Element::default()
            }),
            XmlEvent::EndElement { .. } => {
                let done = stack.pop().ok_or("unbalanced elements")?;
                stack
                    .last_mut()
                    .ok_or("unbalanced elements")?
                    .children
                    .push(done);
            }
            XmlEvent::Characters(s) | XmlEvent::CData(s) => {
                if let Some(top) = stack.last_mut() {
                    top.text.push_str(&s);
                }
            }
            _ => {}
        }
    }
    let mut root = stack.pop().ok_or("empty document")?;
    if !stack.is_empty() {
        return Err("unclosed elements".into());
    }
    root.children.pop().ok_or_else(|| "no root element".into())
}

/// Whether a rule's `<domains>` holds `domain_id` (`<id>` or `<id_range>`).
pub(super) fn covers_domain(rule: &Element, domain_id: u16) -> Option<bool> {
    let domains = rule.path(&["domains"])?;
    Some(domains.children.iter().any(|d| match d.name.as_str() {
        "id" => d.text.trim().parse::<u16>().ok() == Some(domain_id),
        "id_range" => {
            let min = d.child_text("min").and_then(|v| v.parse::<u16>().ok());
            let max = d.child_text("max").and_then(|v| v.parse::<u16>().ok());
            (min.is_some() || max.is_some())
                && min.map_or(true, |m| m <= domain_id)
                && max.map_or(true, |m| domain_id <= m)
        }
        _ => false,
    }))
}

/// Whether a grant lets its participant join `domain_id` (an ALLOW default, or an allow
/// rule on the domain that allows something), as the DDS Security access control decides.
pub(super) fn grant_allows_domain(grant: &Element, domain_id: u16) -> bool {
    grant.child_text("default") == Some("ALLOW")
        || grant.children_named("allow_rule").any(|r| {
            covers_domain(r, domain_id).unwrap_or(false)
                && r.children
                    .iter()
                    .any(|c| matches!(c.name.as_str(), "publish" | "subscribe" | "relay"))
        })
}

/// An XML Schema `dateTime` (`2030-05-01T00:00:00`, optional fraction, `Z` or `±hh:mm`;
/// no zone means UTC, as DDS Security says) as a time.
pub fn parse_xsd_datetime(s: &str) -> Option<SystemTime> {
    let s = s.trim();
    let (date, time) = s.split_once('T')?;
    let mut d = date.split('-');
    let (y, mo, da) = (d.next()?, d.next()?, d.next()?);
    if d.next().is_some() || y.len() != 4 || mo.len() != 2 || da.len() != 2 {
        return None;
    }
    let (clock, offset_s): (&str, i64) = if let Some(c) = time.strip_suffix('Z') {
        (c, 0)
    } else if let Some(i) = time.rfind(['+', '-']).filter(|&i| i >= 8) {
        let (c, z) = time.split_at(i);
        let sign = if z.starts_with('-') { -1 } else { 1 };
        let (hh, mm) = z[1..].split_once(':')?;
        if hh.len() != 2 || mm.len() != 2 {
            return None;
        }
        (
            c,
            sign * (hh.parse::<i64>().ok()? * 3600 + mm.parse::<i64>().ok()? * 60),
        )
    } else {
        (time, 0)
    };
    let (hms, _fraction) = match clock.split_once('.') {
        Some((a, f)) if !f.is_empty() && f.chars().all(|c| c.is_ascii_digit()) => (a, f),
        Some(_) => return None,
        None => (clock, ""),
    };
    let mut t = hms.split(':');
    let (h, mi, se) = (t.next()?, t.next()?, t.next()?);
    if t.next().is_some() || [h, mi, se].iter().any(|p| p.len() != 2) {
        return None;
    }
    let num = |p: &str| p.parse::<u8>().ok();
    let dt = DateTime::new(
        y.parse().ok()?,
        num(mo)?,
        num(da)?,
        num(h)?,
        num(mi)?,
        num(se)?,
    )
    .ok()?;
    let local = dt.unix_duration().as_secs() as i64;
    let utc = u64::try_from(local - offset_s).ok()?;
    Some(UNIX_EPOCH + Duration::from_secs(utc))
}

/// A time as `YYYY-MM-DDTHH:MM:SSZ` (UTC, whole seconds).
pub fn format_time(t: SystemTime) -> String {
    let secs = t.duration_since(UNIX_EPOCH).unwrap_or_default().as_secs();
    match DateTime::from_unix_duration(Duration::from_secs(secs)) {
        Ok(dt) => dt.to_string(),
        Err(_) => format!("{secs} s after 1970-01-01T00:00:00Z"),
    }
}
