//! SROS2 (DDS Security) between `armcmm demo` and `armcmm node`, with keystores the tests
//! make like sros2 does (openssl, sros2's XSLT, the launch notes' least-privilege policy).
//! A secured node takes control points from a demo of its keystore; a demo that is not
//! secured, or whose identity comes from another CA, or whose certificate has expired, or
//! whose enclave may not publish `reference_point` (or forged its own grant) feeds it
//! nothing. Every refusal is followed, on the same node, by a demo of the keystore whose
//! readings do become control points: the node was listening all along. Peers made here
//! (without armcmm's start check) show what the node checks of a peer's dates: its grant's,
//! not its certificate's. Fast DDS 2.9.1 with the same keystore: topics, and services
//! under the governance the launch notes give for it.

use crate::support::{node as node_support, sros2};

use node_support::*;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant, SystemTime};

const NODE: &str = "/armcmm/node";
const DEMO: &str = "/armcmm/demo";
const SECURITY_VARS: [&str; 4] = [
    "ROS_SECURITY_ENABLE",
    "ROS_SECURITY_STRATEGY",
    "ROS_SECURITY_KEYSTORE",
    "ROS_SECURITY_ENCLAVE_OVERRIDE",
];

/// Waits until `path` contains `needle` (true) or `secs` pass (false).
fn wait_log(path: &Path, needle: &str, secs: u64) -> bool {
    let end = Instant::now() + Duration::from_secs(secs);
    while Instant::now() < end {
        if std::fs::read_to_string(path)
            .map(|t| t.contains(needle))
            .unwrap_or(false)
        {
            return true;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    false
}

/// Waits for `child` to exit; panics after `secs`.
fn wait_exit(child: &mut Child, secs: u64, what: &str) -> ExitStatus {
    let end = Instant::now() + Duration::from_secs(secs);
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        if Instant::now() > end {
            let _ = child.kill();
            panic!("{what} did not exit within {secs} s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A secured node on its own domain with a fresh keystore.
struct Rig {
    dir: PathBuf,
    ks: PathBuf,
    domain: u16,
    node: NodeProc,
}

impl Rig {
    fn start(tag: &str, domain: u16, enclaves: &[&str]) -> Rig {
        let (dir, ks) = Rig::keystore(tag, domain, enclaves);
        Rig::start_node(dir, ks, domain)
    }

    /// A fresh directory with a keystore for the node, the demo and `enclaves`.
    fn keystore(tag: &str, domain: u16, enclaves: &[&str]) -> (PathBuf, PathBuf) {
        let dir = common::temp_dir(&format!("node-security-{tag}"));
        let mut all = vec![NODE, DEMO];
        all.extend_from_slice(enclaves);
        let ks = sros2::keystore(&dir.join("ks"), domain, &all);
        (dir, ks)
    }

    /// Starts the secured node in `dir` with keystore `ks`.
    fn start_node(dir: PathBuf, ks: PathBuf, domain: u16) -> Rig {
        let cal = dir.join("cal.yaml");
        std::fs::copy(common::nominal_path(), &cal).unwrap();
        let env = sros2::secure_env(&ks, "Enforce");
        let env: Vec<(&str, &str)> = env.iter().map(|(a, b)| (a.as_str(), b.as_str())).collect();
        let node = start_node_env(
            &dir,
            domain,
            &[
                "-p",
                &format!("calibration_file:={}", cal.display()),
                // The demo runs at --speed 20 on the clock: stillness judged to match.
                "-p",
                "pairing.window:=0.0025",
                "-p",
                "pairing.speed_limit:=0.04",
                "--enclave",
                NODE,
            ],
            &env,
        );
        let ready = format!("domain {domain}, calibration");
        assert!(
            wait_log(&node.log, &ready, 60),
            "the secured node did not start:\n{}",
            node.log_text()
        );
        assert!(
            node.log_text()
                .contains(&format!("DDS Security on (Enforce): enclave `{NODE}`")),
            "{}",
            node.log_text()
        );
        Rig {
            dir,
            ks,
            domain,
            node,
        }
    }

    /// Starts `armcmm demo` (8 still poses at 20x) with `env` (no other security variable)
    /// and `ros_args`; its log goes to `<tag>.log`.
    fn demo(
        &self,
        tag: &str,
        env: &[(String, String)],
        ros_args: &[&str],
        repeat: bool,
    ) -> (Child, PathBuf) {
        let log = self.dir.join(format!("{tag}.log"));
        let mut cmd = common::armcmm();
        cmd.args(["demo", "--nominal"])
            .arg(common::nominal_path())
            .args([
                "--poses",
                "8",
                "--speed",
                "20",
                "--rate",
                "200",
                "--start-delay",
                "3",
            ]);
        if repeat {
            cmd.arg("--repeat");
        }
        for v in SECURITY_VARS {
            cmd.env_remove(v);
        }
        cmd.arg("--ros-args")
            .args(ros_args)
            .env("ROS_DOMAIN_ID", self.domain.to_string())
            .env_remove("RUST_LOG")
            .envs(env.iter().map(|(a, b)| (a, b)))
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).unwrap());
        (cmd.spawn().expect("spawn armcmm demo"), log)
    }

    /// Runs a demo that must feed nothing to completion; returns its exit status and log.
    /// Panics if the node received anything on `reference_point` meanwhile.
    fn feeds_nothing(
        &self,
        tag: &str,
        env: &[(String, String)],
        ros_args: &[&str],
    ) -> (ExitStatus, String) {
        let (mut child, log) = self.demo(tag, env, ros_args, false);
        let status = wait_exit(&mut child, 90, tag);
        let log = std::fs::read_to_string(log).unwrap_or_default();
        let node_log = self.node.log_text();
        assert!(
            !node_log.contains("control point") && !node_log.contains("reference point"),
            "the node took readings from the {tag} demo:\n{node_log}\n--- demo:\n{log}"
        );
        (status, log)
    }

    /// A demo of the keystore's own demo enclave: its readings become control points.
    fn accepts_the_keystore_demo(&self) {
        let env = sros2::secure_env(&self.ks, "Enforce");
        let (mut child, log) = self.demo("secure-demo", &env, &["--enclave", DEMO], true);
        let got = wait_log(&self.node.log, "control point 3 captured", 120);
        let _ = Command::new("kill")
            .args(["-INT", &child.id().to_string()])
            .status();
        let _ = wait_exit(&mut child, 20, "the secure demo");
        assert!(
            got,
            "the keystore's demo fed no control points:\n{}\n--- demo:\n{}",
            self.node.log_text(),
            std::fs::read_to_string(log).unwrap_or_default()
        );
    }
}

fn published_readings(demo_log: &str) -> bool {
    demo_log.contains("session 0 done") && demo_log.contains("8 reference readings")
}

#[test]
fn a_secure_demo_feeds_the_secured_node() {
    let rig = Rig::start("ok", 40, &[]);
    rig.accepts_the_keystore_demo();
    let points = std::fs::read_to_string(rig.dir.join("cal.points.csv")).unwrap();
    // A header and one row per control point.
    assert!(points.lines().count() > 3, "{points}");
}

#[test]
fn unsecured_demos_feed_nothing() {
    let rig = Rig::start("unsecured", 41, &[]);
    let (status, log) = rig.feeds_nothing("plain", &[], &[]);
    assert!(status.success() && published_readings(&log), "{log}");
    // Permissive without its enclave: a warning and an unsecured participant.
    let env = sros2::secure_env(&rig.ks, "Permissive");
    let (status, log) = rig.feeds_nothing("permissive", &env, &["--enclave", "/armcmm/nowhere"]);
    assert!(status.success() && published_readings(&log), "{log}");
    assert!(
        log.contains("starting without security (Permissive)"),
        "{log}"
    );
    rig.accepts_the_keystore_demo();
}

#[test]
fn a_demo_with_an_identity_from_another_ca_feeds_nothing() {
    let rig = Rig::start("rogue-ca", 42, &[]);
    // Another keystore, made the same way: same CA name, same policy, other keys.
    let rogue = sros2::keystore(&rig.dir.join("rogue"), rig.domain, &[DEMO]);
    let env = sros2::secure_env(&rogue, "Enforce");
    let (status, log) = rig.feeds_nothing("rogue", &env, &["--enclave", DEMO]);
    assert!(status.success() && published_readings(&log), "{log}");
    assert!(log.contains("DDS Security on (Enforce)"), "{log}");
    rig.accepts_the_keystore_demo();
}

#[test]
fn a_demo_whose_certificate_expired_refuses_to_start() {
    let rig = Rig::start("expired", 43, &[]);
    // The same keystore (same CA), the demo's certificate and grant from 2020 to 2021.
    let expired = rig.dir.join("expired");
    let st = Command::new("cp")
        .arg("-a")
        .arg(&rig.ks)
        .arg(&expired)
        .status()
        .unwrap();
    assert!(st.success());
    sros2::keystore_with(
        &expired,
        rig.domain,
        &sros2::policy(),
        &[DEMO],
        Some(("20200101000000Z", "20210101000000Z")),
    );
    let env = sros2::secure_env(&expired, "Enforce");
    let (status, log) = rig.feeds_nothing("expired", &env, &["--enclave", DEMO]);
    assert!(!status.success(), "{log}");
    let cert = sros2::enclave_dir(&expired, DEMO).join("cert.pem");
    assert!(
        log.contains(&format!(
            "{}: the certificate expired on 2021-01-01T00:00:00Z",
            cert.display()
        )),
        "{log}"
    );
    // Refused before any participant existed: nothing from the DDS stack in its log.
    assert!(!log.contains("rustdds"), "{log}");
    // Permissive does not drop a configured security either.
    let env = sros2::secure_env(&expired, "Permissive");
    let (status, log) = rig.feeds_nothing("expired-permissive", &env, &["--enclave", DEMO]);
    assert!(!status.success() && log.contains("expired on"), "{log}");
    rig.accepts_the_keystore_demo();
}

#[test]
fn an_enclave_without_the_publish_grant_cannot_feed_reference_point() {
    let rig = Rig::start("grant", 44, &["/armcmm/arm", "/armcmm/viewer"]);
    let env = sros2::secure_env(&rig.ks, "Enforce");
    // The arm driver's enclave may publish joint_states only: the demo's reference_point
    // writer is refused by its own participant.
    let (status, log) = rig.feeds_nothing("arm-enclave", &env, &["--enclave", "/armcmm/arm"]);
    assert!(!status.success(), "{log}");
    assert!(log.contains("not allowed by security"), "{log}");

    // A viewer's genuine identity with a grant it signed itself (another permissions CA):
    // its own participant lets it publish, the node refuses its permissions.
    let forged_policy = rig.dir.join("forged_policy.xml");
    std::fs::write(
        &forged_policy,
        r#"<policy version="0.2.0"><enclaves><enclave path="/armcmm/viewer"><profiles>
<profile ns="/" node="armcmm_demo">
  <topics publish="ALLOW"><topic>joint_states</topic><topic>reference_point</topic><topic>/rosout</topic></topics>
  <topics publish="ALLOW" subscribe="ALLOW"><topic>/parameter_events</topic></topics>
  <topics subscribe="ALLOW"><topic>/clock</topic></topics>
  <services reply="ALLOW"><service>~/*</service></services>
</profile></profiles></enclave></enclaves></policy>"#,
    )
    .unwrap();
    let signer = sros2::keystore_with(
        &rig.dir.join("signer"),
        rig.domain,
        &forged_policy,
        &["/armcmm/viewer"],
        None,
    );
    let forged = rig.dir.join("forged");
    let d = sros2::enclave_dir(&forged, "/armcmm/viewer");
    std::fs::create_dir_all(&d).unwrap();
    let genuine = sros2::enclave_dir(&rig.ks, "/armcmm/viewer");
    let theirs = sros2::enclave_dir(&signer, "/armcmm/viewer");
    for (from, file) in [
        (&genuine, "identity_ca.cert.pem"),
        (&genuine, "cert.pem"),
        (&genuine, "key.pem"),
        (&theirs, "permissions_ca.cert.pem"),
        (&theirs, "governance.p7s"),
        (&theirs, "permissions.p7s"),
    ] {
        std::fs::copy(from.join(file), d.join(file)).unwrap();
    }
    let env = sros2::secure_env(&forged, "Enforce");
    let (status, log) = rig.feeds_nothing("forged-grant", &env, &["--enclave", "/armcmm/viewer"]);
    assert!(status.success() && published_readings(&log), "{log}");
    rig.accepts_the_keystore_demo();
}

#[test]
fn enforce_without_the_enclave_exits_at_once_before_any_participant() {
    let dir = common::temp_dir("node-security-enforce");
    let domain = 45;
    let ks = sros2::keystore(&dir.join("ks"), domain, &[NODE]);
    let cal = dir.join("cal.yaml");
    std::fs::copy(common::nominal_path(), &cal).unwrap();
    let cal_arg = format!("calibration_file:={}", cal.display());
    let run = |env: &[(String, String)], enclave: &str| {
        let mut n = start_node_env(
            &dir,
            domain,
            &["-p", &cal_arg, "--enclave", enclave],
            &env.iter()
                .map(|(a, b)| (a.as_str(), b.as_str()))
                .collect::<Vec<_>>(),
        );
        let status = wait_exit(&mut n.child, 20, "armcmm node");
        (status, n.log_text())
    };
    let enforce = sros2::secure_env(&ks, "Enforce");
    let (status, log) = run(&enforce, "/armcmm/nowhere");
    assert!(!status.success(), "{log}");
    let want = sros2::enclave_dir(&ks, "/armcmm/nowhere");
    assert!(
        log.contains(&format!(
            "DDS Security: the enclave `/armcmm/nowhere` has no directory {}",
            want.display()
        )),
        "{log}"
    );
    assert!(
        !log.contains("rustdds") && !log.contains("domain 45,"),
        "{log}"
    );

    let no_keystore: Vec<(String, String)> = enforce[..2].to_vec();
    let (status, log) = run(&no_keystore, NODE);
    assert!(!status.success(), "{log}");
    assert!(log.contains("ROS_SECURITY_KEYSTORE is not set"), "{log}");

    // The demo refuses the same way.
    let mut demo = common::armcmm()
        .args(["demo", "--nominal"])
        .arg(common::nominal_path())
        .args(["--ros-args", "--enclave", "/armcmm/nowhere"])
        .env("ROS_DOMAIN_ID", domain.to_string())
        .envs(enforce.iter().map(|(a, b)| (a, b)))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let status = wait_exit(&mut demo, 20, "armcmm demo");
    let mut err = String::new();
    std::io::Read::read_to_string(demo.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(
        !status.success() && err.contains("has no directory"),
        "{err}"
    );

    // Permissive starts an unsecured node, with a warning.
    let permissive = sros2::secure_env(&ks, "Permissive");
    let node = start_node_env(
        &dir,
        domain,
        &["-p", &cal_arg, "--enclave", "/armcmm/nowhere"],
        &permissive
            .iter()
            .map(|(a, b)| (a.as_str(), b.as_str()))
            .collect::<Vec<_>>(),
    );
    assert!(
        wait_log(&node.log, "domain 45, calibration", 60),
        "{}",
        node.log_text()
    );
    let (_, ok, log) = node.interrupt();
    assert!(ok, "{log}");
    assert!(
        log.contains("starting without security (Permissive)"),
        "{log}"
    );
}

/// A Fast DDS participant's security properties (as rmw_fastrtps sets them) for the
/// enclave directory `e`, as a default XML profile.
fn fastdds_profile(e: &Path) -> String {
    let f = |name: &str| format!("file://{}", e.join(name).display());
    let props = [
        ("dds.sec.auth.plugin", "builtin.PKI-DH".to_string()),
        (
            "dds.sec.auth.builtin.PKI-DH.identity_ca",
            f("identity_ca.cert.pem"),
        ),
        (
            "dds.sec.auth.builtin.PKI-DH.identity_certificate",
            f("cert.pem"),
        ),
        ("dds.sec.auth.builtin.PKI-DH.private_key", f("key.pem")),
        ("dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC".to_string()),
        (
            "dds.sec.access.plugin",
            "builtin.Access-Permissions".to_string(),
        ),
        (
            "dds.sec.access.builtin.Access-Permissions.permissions_ca",
            f("permissions_ca.cert.pem"),
        ),
        (
            "dds.sec.access.builtin.Access-Permissions.governance",
            f("governance.p7s"),
        ),
        (
            "dds.sec.access.builtin.Access-Permissions.permissions",
            f("permissions.p7s"),
        ),
    ];
    let props: String = props
        .iter()
        .map(|(n, v)| format!("<property><name>{n}</name><value>{v}</value></property>\n"))
        .collect();
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"><profiles>
<participant profile_name="secure" is_default_profile="true"><rtps><propertiesPolicy><properties>
{props}</properties></propertiesPolicy></rtps></participant>
</profiles></dds>
"#
    )
}

/// What a secured node and the Fast DDS peer exchanged over one script.
struct FastDdsRun {
    /// The peer's exit status and stderr.
    ok: bool,
    stderr: String,
    /// Its output lines (`P` positions, `C` calls).
    text: String,
    node_log: String,
    /// The probe positions the node had to publish for the streamed session.
    expected: Vec<(i64, i64, nalgebra::Vector3<f64>)>,
    session: armcmm::sim::Session,
    nominal: armcmm::CalibrationFile,
    cal_path: PathBuf,
}

/// A secured node and the Fast DDS peer on one keystore (governance data protection
/// `data_protection`), the peer running `script` (`{session}` = the streamed session file,
/// `{n}` = its joint states).
fn fast_dds_run(tag: &str, domain: u16, data_protection: &str, script: &str) -> FastDdsRun {
    use armcmm::sim::{Session, SimConfig};
    use armcmm::CalibrationFile;

    let peer = super::fastdds::peer();
    let dir = common::temp_dir(&format!("node-security-{tag}"));
    // The shipped policy plus an enclave for the peer: it plays arm, tracker and operator.
    let policy = dir.join("policy.xml");
    let shipped = std::fs::read_to_string(sros2::policy()).unwrap();
    let peer_enclave = r#"    <enclave path="/armcmm/fastdds_peer">
      <profiles>
        <profile ns="/" node="fastdds_peer">
          <topics publish="ALLOW"><topic>joint_states</topic><topic>reference_point</topic></topics>
          <topics subscribe="ALLOW"><topic>probe/position</topic></topics>
          <services request="ALLOW">
            <service>/armcmm/calibrate</service>
            <service>/armcmm/capture_point</service>
            <service>/armcmm/clear_points</service>
          </services>
        </profile>
      </profiles>
    </enclave>
  </enclaves>"#;
    std::fs::write(&policy, shipped.replace("  </enclaves>", peer_enclave)).unwrap();
    let mut cmd = Command::new("bash");
    cmd.arg(common::repo().join("tests/sros2/keystore.sh"))
        .arg(dir.join("ks"))
        .arg(domain.to_string())
        .arg(&policy)
        .args([NODE, "/armcmm/fastdds_peer"])
        .env("DATA_PROTECTION", data_protection);
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let ks = dir.join("ks");
    let profile = dir.join("fastdds_profile.xml");
    std::fs::write(
        &profile,
        fastdds_profile(&sros2::enclave_dir(&ks, "/armcmm/fastdds_peer")),
    )
    .unwrap();

    let cal_path = dir.join("cal.yaml");
    std::fs::copy(common::nominal_path(), &cal_path).unwrap();
    let nominal = CalibrationFile::read(&cal_path).unwrap();
    let session = Session::new(
        &nominal.params,
        SimConfig {
            seed: 22,
            geometry_seed: 6,
            poses: 30,
            rate_hz: 100.0,
            ..SimConfig::default()
        },
    )
    .unwrap();
    let (lines, expected) = super::fastdds::session_lines(&dir, &nominal, &session);
    let script_path = dir.join("script.txt");
    std::fs::write(
        &script_path,
        script
            .replace("{session}", &lines.display().to_string())
            .replace("{n}", &expected.len().to_string()),
    )
    .unwrap();

    let env = sros2::secure_env(&ks, "Enforce");
    let env: Vec<(&str, &str)> = env.iter().map(|(a, b)| (a.as_str(), b.as_str())).collect();
    let node = start_node_env(
        &dir,
        domain,
        &[
            "-p",
            &format!("calibration_file:={}", cal_path.display()),
            "--enclave",
            NODE,
        ],
        &env,
    );
    assert!(
        wait_log(&node.log, &format!("domain {domain}, calibration"), 60),
        "{}",
        node.log_text()
    );
    let result = dir.join("peer.out");
    let run = Command::new(&peer)
        .arg(domain.to_string())
        .arg("/armcmm")
        .arg(&script_path)
        .arg(&result)
        .env("FASTRTPS_DEFAULT_PROFILES_FILE", &profile)
        .output()
        .unwrap();
    let (_, node_ok, node_log) = node.interrupt();
    assert!(node_ok, "{node_log}");
    FastDdsRun {
        ok: run.status.success(),
        stderr: String::from_utf8_lossy(&run.stderr).into_owned(),
        text: std::fs::read_to_string(&result).unwrap_or_default(),
        node_log,
        expected,
        session,
        nominal,
        cal_path,
    }
}

impl FastDdsRun {
    /// Every probe position the node published came back to the peer, bit for bit.
    fn assert_all_positions(&self) {
        let positions: Vec<Vec<&str>> = self
            .text
            .lines()
            .filter(|l| l.starts_with("P "))
            .map(|l| l.split(' ').collect())
            .collect();
        assert_eq!(
            positions.len(),
            self.expected.len(),
            "none lost, none extra; peer: {}\nnode log:\n{}",
            self.stderr,
            self.node_log
        );
        for (k, (p, (sec, ns, e))) in positions.iter().zip(&self.expected).enumerate() {
            assert_eq!(p[1].parse::<i64>().unwrap(), *sec);
            assert_eq!(p[2].parse::<i64>().unwrap(), *ns);
            for (got, want) in p[4..7].iter().zip([e.x, e.y, e.z]) {
                let got: f64 = got.parse().unwrap();
                assert_eq!(got.to_bits(), want.to_bits(), "position {k}");
            }
        }
    }
}

#[test]
fn fast_dds_with_the_same_keystore_feeds_the_secured_node() {
    // sros2's default governance: submessages and payloads encrypted. Topics work both
    // ways; a request whose encrypted payload needs padding (std_srvs/Trigger's 5 bytes
    // always do) is lost: RustDDS 0.15 finds the payload's CryptoFooter at a fixed offset
    // from the end of the DATA submessage and so reads Fast DDS's alignment padding into
    // the MAC (a known limit, in the README).
    let r = fast_dds_run(
        "fastdds",
        46,
        "ENCRYPT",
        "wait_match\nstream {session} 3000 {n}\ncall trigger capture_point\n",
    );
    r.assert_all_positions();
    let captured = r
        .node_log
        .lines()
        .filter(|l| l.contains("control point") && l.contains("captured"))
        .count();
    assert!(
        captured >= 25,
        "30 still poses streamed: {captured} captured\n{}",
        r.node_log
    );
    assert!(
        !r.ok && r.stderr.contains("service capture_point: no reply"),
        "the padded Trigger request was expected to be lost (RustDDS fixed?): {}{}",
        r.stderr,
        r.text
    );
    assert!(
        r.node_log
            .contains("The ring crypto library gives 'Unspecified' error"),
        "{}",
        r.node_log
    );
}

#[test]
fn fast_dds_services_work_with_payloads_protected_by_submessage_encryption() {
    use armcmm::{model, CalibrationFile};
    use rand::{Rng, SeedableRng};

    // The governance the launch notes give for Fast DDS callers: data_protection_kind NONE
    // under metadata_protection_kind ENCRYPT (every DATA submessage, payload included, is
    // still encrypted and authenticated; only the payload's second, end-to-end layer goes).
    let r = fast_dds_run(
        "fastdds-services",
        47,
        "NONE",
        "wait_match\ncall trigger clear_points\nstream {session} 3000 {n}\nsleep 0.8\n\
         call calibrate calibrate default 1\ncall trigger capture_point\n",
    );
    assert!(
        r.ok,
        "secure Fast DDS peer failed: {}\n{}",
        r.stderr, r.node_log
    );
    r.assert_all_positions();
    let calls: Vec<&str> = r.text.lines().filter(|l| l.starts_with("C ")).collect();
    assert_eq!(calls.len(), 3, "{}", r.text);
    assert!(calls[0].starts_with("C clear_points 1"), "{}", calls[0]);
    let f: Vec<&str> = calls[1].split(' ').collect();
    assert_eq!(
        (f[1], f[2]),
        ("calibrate", "1"),
        "{}\n{}",
        calls[1],
        r.node_log
    );
    let points_used: usize = f[3].parse().unwrap();
    assert!(points_used >= 25, "{}", calls[1]);
    assert!(calls[2].starts_with("C capture_point 0"), "{}", calls[2]);
    let applied = CalibrationFile::read(&r.cal_path).unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    let (mut e_nom, mut e_cal) = (0.0f64, 0.0f64);
    for _ in 0..300 {
        let q: [f64; 6] = std::array::from_fn(|_| rng.gen_range(-2.5..2.5));
        let t = model::position(r.session.truth(), &q);
        e_nom = e_nom.max((model::position(&r.nominal.params, &q) - t).norm());
        e_cal = e_cal.max((model::position(&applied.params, &q) - t).norm());
    }
    assert!(
        e_cal < 0.05 * e_nom,
        "nominal {e_nom:e} m, calibrated {e_cal:e} m"
    );
}

/// A RustDDS participant made here, without `armcmm`'s start check, in enclave `tracker`
/// of `ks`, with a `reference_point` publisher; its spinner runs on a thread.
struct Peer {
    node: ros2_client::Node,
    publisher: ros2_client::Publisher<armcmm::ros::msgs::PointStamped>,
    _context: ros2_client::Context,
}

impl Peer {
    fn start(ks: &Path, domain: u16) -> Peer {
        use ros2_client::qos::{Durability, History, Reliability, WhenFull};
        use ros2_client::{
            Context, ContextOptions, MessageTypeName, Name, NodeName, NodeOptions, QosProfile,
        };
        let dir = sros2::enclave_dir(ks, "/armcmm/tracker");
        let context = Context::with_options(
            ContextOptions::new()
                .domain_id(domain)
                .enable_security(&dir, String::new()),
        )
        .unwrap_or_else(|e| panic!("participant with {}: {e:?}", dir.display()));
        let mut node = context
            .new_node(
                NodeName::new("/", "tracker").unwrap(),
                NodeOptions::new().enable_rosout(false),
            )
            .unwrap();
        let qos = QosProfile::publisher_default()
            .reliability(Reliability::Reliable {
                when_full: WhenFull::Fail,
            })
            .durability(Durability::Volatile)
            .history(History::KeepLast { depth: 10 });
        let topic = node
            .create_topic(
                &Name::new("/", "reference_point").unwrap(),
                MessageTypeName::new("geometry_msgs", "PointStamped"),
                &qos,
            )
            .unwrap();
        let publisher = node.create_publisher(&topic, Some(qos)).unwrap();
        let spinner = node.spinner().unwrap();
        std::thread::spawn(move || futures::executor::block_on(spinner.spin()));
        Peer {
            node,
            publisher,
            _context: context,
        }
    }

    /// Whether the node's `reference_point` reader has matched this publisher.
    fn matched(&self) -> bool {
        self.publisher.get_subscription_count(&self.node) > 0
    }
}

/// Waits until `cond` holds (true) or `secs` pass (false).
fn wait_for(secs: u64, cond: impl Fn() -> bool) -> bool {
    let end = Instant::now() + Duration::from_secs(secs);
    while Instant::now() < end {
        if cond() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    false
}

/// Rewrites the tracker's grant in `ks` to end at `not_after` (XSD dateTime) and signs it
/// again with the keystore's permissions CA.
fn regrant_tracker(ks: &Path, not_after: &str) {
    let d = sros2::enclave_dir(ks, "/armcmm/tracker");
    let xml = std::fs::read_to_string(d.join("permissions.xml")).unwrap();
    let a = xml.find("<not_after>").unwrap() + "<not_after>".len();
    let b = xml.find("</not_after>").unwrap();
    std::fs::write(
        d.join("permissions.xml"),
        format!("{}{not_after}{}", &xml[..a], &xml[b..]),
    )
    .unwrap();
    sros2::sign(ks, &d.join("permissions.xml"), &d.join("permissions.p7s"));
}

#[test]
fn a_peer_is_refused_for_its_expired_grant_but_not_for_its_expired_certificate() {
    // The peers here are RustDDS participants made by the test, without armcmm's start
    // check; RustDDS itself refuses to create a participant whose own grant is not valid.
    let domain = 48;
    let (dir, ks) = Rig::keystore("peer-dates", domain, &["/armcmm/tracker"]);
    let copy = |tag: &str| {
        let to = dir.join(tag);
        let st = Command::new("cp")
            .arg("-a")
            .arg(&ks)
            .arg(&to)
            .status()
            .unwrap();
        assert!(st.success());
        to
    };
    // The same CA; an expired certificate (2020 to 2021) with a grant re-signed to 2036.
    let lapsed_cert = copy("lapsed-cert");
    sros2::keystore_with(
        &lapsed_cert,
        domain,
        &sros2::policy(),
        &["/armcmm/tracker"],
        Some(("20200101000000Z", "20210101000000Z")),
    );
    regrant_tracker(&lapsed_cert, "2036-01-01T00:00:00");
    // A valid certificate whose grant ends 8 s from now: the peer starts while it holds,
    // the node only after it ended (a long-running participant whose grant lapsed).
    let short_grant = copy("short-grant");
    let grant_end = SystemTime::now() + Duration::from_secs(8);
    regrant_tracker(&short_grant, &armcmm::ros::security::format_time(grant_end));
    let lapsed_grant = Peer::start(&short_grant, domain);
    let valid = Peer::start(&ks, domain);
    let lapsed_certificate = Peer::start(&lapsed_cert, domain);
    while SystemTime::now() < grant_end + Duration::from_secs(1) {
        std::thread::sleep(Duration::from_millis(50));
    }
    let rig = Rig::start_node(dir, ks, domain);
    let t0 = Instant::now();
    assert!(
        wait_for(60, || valid.matched()),
        "the valid tracker never matched:\n{}",
        rig.node.log_text()
    );
    let handshake = t0.elapsed();
    // RustDDS 0.15 does not check a peer's certificate dates, only its grant's.
    assert!(
        wait_for(60, || lapsed_certificate.matched()),
        "an expired certificate with a valid grant was refused (RustDDS now checks \
         certificate dates? update the README and launch-notes/SECURITY.md)"
    );
    // All three started together: give the last one the valid one's handshake time
    // again, and 3 s.
    std::thread::sleep(handshake + Duration::from_secs(3));
    assert!(
        !lapsed_grant.matched(),
        "a peer whose grant had expired was let in"
    );
}
