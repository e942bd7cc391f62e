use super::documents::{covers_domain, parse_xml, smime_content};
use super::*;
use std::time::UNIX_EPOCH;

#[test]
fn enclave_names_follow_rcl() {
    for ok in ["/", "/a", "/calib/tracker", "/a_1/b2"] {
        assert!(validate_enclave_name(ok).is_ok(), "{ok}");
    }
    for bad in ["", "a", "/a/", "//a", "/a//b", "/1a", "/a-b", "/a b"] {
        assert!(validate_enclave_name(bad).is_err(), "{bad}");
    }
    assert!(validate_enclave_name(&format!("/{}", "a".repeat(254))).is_ok());
    assert!(validate_enclave_name(&format!("/{}", "a".repeat(255))).is_err());
}

#[test]
fn enclave_directories_follow_rcl() {
    let ks = Path::new("/ks");
    assert_eq!(enclave_dir(ks, "/"), Path::new("/ks/enclaves"));
    assert_eq!(
        enclave_dir(ks, "/calib/tracker"),
        Path::new("/ks/enclaves/calib/tracker")
    );
}

#[test]
fn the_environment_is_read_as_rcl_reads_it() {
    let env = |pairs: &[(&str, &str)]| {
        let pairs: Vec<(String, String)> = pairs
            .iter()
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .collect();
        SecurityEnv::from_lookup(move |n| {
            pairs
                .iter()
                .find(|(k, _)| k == n)
                .map(|(_, v)| OsString::from(v))
        })
    };
    assert!(env(&[("ROS_SECURITY_ENABLE", "true")]).enabled());
    for off in ["True", "1", "yes", ""] {
        assert!(!env(&[("ROS_SECURITY_ENABLE", off)]).enabled(), "{off}");
    }
    assert!(!env(&[]).enabled());
    assert_eq!(
        env(&[("ROS_SECURITY_STRATEGY", "Enforce")]).strategy(),
        Strategy::Enforce
    );
    for p in ["enforce", "ENFORCE", "Permissive", ""] {
        assert_eq!(
            env(&[("ROS_SECURITY_STRATEGY", p)]).strategy(),
            Strategy::Permissive,
            "{p}"
        );
    }
    let e = env(&[
        ("ROS_SECURITY_KEYSTORE", ""),
        ("ROS_SECURITY_ENCLAVE_OVERRIDE", ""),
    ]);
    assert_eq!(e.keystore, None);
    assert_eq!(e.enclave_override, None);
}

#[test]
fn xsd_datetimes() {
    let at = |s| parse_xsd_datetime(s).map(|t| t.duration_since(UNIX_EPOCH).unwrap().as_secs());
    // 2020-05-01T00:00:00Z = 18383 days after the epoch.
    assert_eq!(at("2020-05-01T00:00:00"), Some(18383 * 86400));
    assert_eq!(at("2020-05-01T00:00:00Z"), Some(18383 * 86400));
    assert_eq!(at("2020-05-01T00:00:00.250"), Some(18383 * 86400));
    assert_eq!(at("2020-05-01T02:00:00+02:00"), Some(18383 * 86400));
    assert_eq!(at("2020-04-30T22:30:00-01:30"), Some(18383 * 86400));
    for bad in [
        "2020-05-01",
        "2020-5-01T00:00:00",
        "2020-05-01T24:00:00",
        "x",
    ] {
        assert_eq!(at(bad), None, "{bad}");
    }
    assert_eq!(
        format_time(UNIX_EPOCH + Duration::from_secs(18383 * 86400 + 3661)),
        "2020-05-01T01:01:01Z"
    );
}

#[test]
fn smime_first_part() {
    let doc = "MIME-Version: 1.0\r\nContent-Type: multipart/signed; protocol=\"application/x-pkcs7-signature\"; micalg=\"sha-256\"; boundary=\"----AB12\"\r\n\r\nThis is an S/MIME signed message\r\n\r\n------AB12\r\nContent-Type: text/plain\r\n\r\n<dds><a>1</a></dds>\r\n\r\n------AB12\r\nContent-Type: application/x-pkcs7-signature; name=\"smime.p7s\"\r\n\r\nMIIB\r\n\r\n------AB12--\r\n";
    assert_eq!(smime_content(doc), Some("<dds><a>1</a></dds>"));
    let x = parse_xml(smime_content(doc).unwrap()).unwrap();
    assert_eq!(x.name, "dds");
    assert_eq!(x.child_text("a"), Some("1"));
    assert_eq!(smime_content("<dds/>"), None);
}

#[test]
fn domain_rules() {
    let x = parse_xml(
        "<r><domains><id>3</id><id_range><min>10</min><max>20</max></id_range><id_range><min>40</min></id_range></domains></r>",
    )
    .unwrap();
    for (d, want) in [
        (3, true),
        (4, false),
        (10, true),
        (20, true),
        (21, false),
        (39, false),
        (40, true),
        (232, true),
    ] {
        assert_eq!(covers_domain(&x, d), Some(want), "{d}");
    }
}

#[test]
fn security_off_is_the_old_behaviour() {
    let p = plan(
        &SecurityEnv::default(),
        Some("/x"),
        0,
        SystemTime::now(),
        true,
    )
    .unwrap();
    assert_eq!(p, Plan::Off);
}

#[test]
fn missing_keystore_enforce_and_permissive() {
    let mut env = SecurityEnv {
        enable: Some("true".into()),
        strategy: Some("Enforce".into()),
        ..SecurityEnv::default()
    };
    let e = plan(&env, None, 0, SystemTime::now(), true).unwrap_err();
    assert!(
        e.to_string().contains("ROS_SECURITY_KEYSTORE is not set"),
        "{e}"
    );
    env.strategy = None;
    let p = plan(&env, None, 0, SystemTime::now(), true).unwrap();
    assert!(matches!(p, Plan::Unsecured { .. }), "{p:?}");
    env.keystore = Some("/nonexistent/keystore".into());
    env.enclave_override = Some("relative".into());
    let e = plan(&env, None, 0, SystemTime::now(), true).unwrap_err();
    assert!(
        e.to_string().contains("ROS_SECURITY_ENCLAVE_OVERRIDE"),
        "{e}"
    );
    env.enclave_override = None;
    match plan(&env, Some("/a/b"), 0, SystemTime::now(), true).unwrap() {
        Plan::Unsecured { warning } => {
            assert!(
                warning.contains("/nonexistent/keystore/enclaves/a/b"),
                "{warning}"
            )
        }
        p => panic!("{p:?}"),
    }
    env.strategy = Some("Enforce".into());
    let e = plan(&env, Some("/a/b"), 0, SystemTime::now(), false).unwrap_err();
    assert!(e.to_string().contains("built without DDS Security"), "{e}");
}
