//! `armcmm node`: the ROS 2 node on ros2-client / RustDDS. Joint states in, probe
//! positions and TF out, diagnostics. Everything that can be checked without DDS (the
//! `--ros-args` rules, parameters, message checks, accounting) lives in the library; this
//! module wires it to DDS.
//!
//! Runtime: one thread runs the message loop (`futures::executor::block_on` over
//! `select_biased!`, joint states first), one runs the ros2-client Spinner (parameter
//! services, discovery), a timer thread sends ticks, and the SIGINT/SIGTERM handler
//! (the `ctrlc` crate) sends a shutdown event into the same channel.

mod wire;

use anyhow::{anyhow, bail, Context as _};
use armcmm::diagnostics::{self, kv, InputStats, Throttle};
use armcmm::ingest::{JointMatcher, ReferenceChecker, Rejection};
use armcmm::msgs::{
    DiagnosticArray, Header, Point, PointStamped, TFMessage, Time, Transform, TransformStamped,
    Vector3,
};
use armcmm::nodeconfig::{self, NodeConfig};
use armcmm::rosargs::{self, RosArgs};
use armcmm::{model, msgs::JointState, CalibrationFile};
use futures::StreamExt;
use ros2_client::{Context, ContextOptions, MessageTypeName, Name, NodeName, NodeOptions};
use std::time::{Duration, SystemTime, UNIX_EPOCH};
use wire::*;

/// Default node name.
pub const NODE_NAME: &str = "armcmm";

/// Wall-clock seconds since the epoch.
fn now_s() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

fn now_time() -> Time {
    let ns = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as i64)
        .unwrap_or(0);
    Time::from_nanos(ns).unwrap_or_default()
}

/// Events from threads other than the message loop.
enum Event {
    Tick,
    Shutdown,
}

/// The node's startup: everything resolved from the command line and the environment.
struct Setup {
    ns: String,
    name: String,
    ros: RosArgs,
    params: Vec<(&'static str, armcmm::rosargs::ParamValue)>,
    cfg: NodeConfig,
    cal: CalibrationFile,
    domain_id: u16,
}

fn setup(raw: &[String]) -> anyhow::Result<Setup> {
    let ros = RosArgs::parse(raw)?;
    if !ros.other.is_empty() {
        bail!(
            "unexpected arguments {:?}; node options go after --ros-args (e.g. --ros-args -p calibration_file:=cal.yaml)",
            ros.other
        );
    }
    if let Some(l) = ros.log_level {
        log::set_max_level(l.to_filter());
    }
    let (ns, name) = ros.node_identity("/", NODE_NAME);
    let given = ros.parameters(&ns, &name)?;
    let (params, unknown) = nodeconfig::merge(&given)?;
    for u in unknown {
        log::warn!("parameter `{u}` is not one of this node's; ignored");
    }
    let cfg = NodeConfig::from_params(&params)?;
    let cal = CalibrationFile::read(&cfg.calibration_file).with_context(|| {
        format!(
            "cannot start without the calibration in use (parameter calibration_file = {})",
            cfg.calibration_file.display()
        )
    })?;
    let domain_id = rosargs::domain_id(std::env::var("ROS_DOMAIN_ID").ok().as_deref())?;
    Ok(Setup {
        ns,
        name,
        ros,
        params,
        cfg,
        cal,
        domain_id,
    })
}

/// Live state of the message path.
struct Live {
    cfg: NodeConfig,
    cal: CalibrationFile,
    matcher: JointMatcher,
    refcheck: ReferenceChecker,
    joints_in: InputStats,
    refs_in: InputStats,
    throttle: Throttle,
    publish_failures: u64,
    window_rejected_base: u64,
}

impl Live {
    fn warn_rejection(&mut self, topic: &str, r: &Rejection) {
        let key = format!("{topic}:{}", r.reason.key());
        if let Some(held) = self.throttle.allow(&key, now_s()) {
            let more = if held > 0 {
                format!(" ({held} more since the last warning)")
            } else {
                String::new()
            };
            log::warn!("{topic}: rejected ({}): {}{more}", r.reason.key(), r.detail);
        }
    }

    /// The probe position for a joint state, or `None` if the message is not usable.
    fn on_joint_state(&mut self, js: &JointState, topic: &str) -> Option<(Time, Point)> {
        let q = match self.matcher.extract(js) {
            Ok(q) => q,
            Err(r) => {
                self.joints_in.reject(r.reason);
                self.warn_rejection(topic, &r);
                return None;
            }
        };
        let p = model::position(&self.cal.params, &q);
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
            let r = Rejection {
                reason: armcmm::ingest::Reject::NonFinite,
                detail: format!("model gave a non-finite position for joints {q:?}"),
            };
            self.joints_in.reject(r.reason);
            self.warn_rejection(topic, &r);
            return None;
        }
        self.joints_in
            .accept(now_s(), js.header.stamp.as_secs_f64());
        Some((
            js.header.stamp,
            Point {
                x: p.x,
                y: p.y,
                z: p.z,
            },
        ))
    }

    fn diagnostics(&mut self, hardware_id: &str) -> DiagnosticArray {
        let now = now_s();
        let (rate, lag) = self.joints_in.roll(now);
        let rejected_now = self.joints_in.rejected_total();
        let (level, message) =
            diagnostics::input_level(rate, rejected_now - self.window_rejected_base);
        self.window_rejected_base = rejected_now;
        let mut jv = self.joints_in.key_values("", rate, lag);
        jv.push(kv("publish_failures", self.publish_failures.to_string()));
        let (rrate, rlag) = self.refs_in.roll(now);
        let rv = self.refs_in.key_values("", rrate, rlag);
        let cal_values = vec![
            kv(
                "calibration_file",
                self.cfg.calibration_file.display().to_string(),
            ),
            kv("base_frame", self.cfg.base_frame.clone()),
        ];
        DiagnosticArray {
            header: Header {
                stamp: now_time(),
                frame_id: String::new(),
            },
            status: vec![
                diagnostics::status(level, "armcmm: joint_states", message, hardware_id, jv),
                diagnostics::status(
                    diagnostics::level::OK,
                    "armcmm: reference_point",
                    format!("{} reference points accepted", self.refs_in.accepted),
                    hardware_id,
                    rv,
                ),
                diagnostics::status(
                    diagnostics::level::OK,
                    "armcmm: calibration",
                    "calibration in use".into(),
                    hardware_id,
                    cal_values,
                ),
            ],
        }
    }
}

/// Runs the node until SIGINT/SIGTERM. `raw`: the arguments after `armcmm node`.
pub fn run(raw: Vec<String>) -> anyhow::Result<()> {
    let s = setup(&raw)?;
    let Setup {
        ns,
        name,
        ros,
        params,
        cfg,
        cal,
        domain_id,
    } = s;
    let resolve = |n: &str| -> anyhow::Result<Name> {
        let full = ros.resolve(n, &ns, &name, NODE_NAME)?;
        Name::parse(&full).map_err(|e| anyhow!("topic name `{full}`: {e:?}"))
    };

    let (events_tx, events_rx) = async_channel::unbounded::<Event>();
    {
        let tx = events_tx.clone();
        ctrlc::set_handler(move || {
            let _ = tx.try_send(Event::Shutdown);
        })
        .context("cannot install the SIGINT handler")?;
    }

    let context = Context::with_options(ContextOptions::new().domain_id(domain_id))
        .map_err(|e| anyhow!("cannot create the DDS participant (domain {domain_id}): {e:?}"))?;
    let initial: Vec<(String, ros2_client::ParameterValue)> = params
        .iter()
        .map(|(n, v)| (n.to_string(), to_ros(v)))
        .collect();
    let mut options = NodeOptions::new().enable_rosout(true);
    for (n, v) in &initial {
        options = options.declare_parameter(n, v.clone());
    }
    let frozen = initial.clone();
    options = options.parameter_validator(Box::new(move |name, value| {
        match frozen.iter().find(|(n, _)| n == name) {
            Some((_, v)) if v == value => Ok(()),
            Some(_) => Err(format!(
                "parameter `{name}` is read-only while the node runs; restart with -p {name}:=..."
            )),
            None => Ok(()),
        }
    }));
    let node_name = NodeName::new(&ns, &name).map_err(|e| anyhow!("node name: {e:?}"))?;
    let mut node = context
        .new_node(node_name, options)
        .map_err(|e| anyhow!("cannot create the node: {e:?}"))?;
    let hardware_id = node.fully_qualified_name();

    // Topics.
    let js_name = resolve("joint_states")?;
    let js_topic = node
        .create_topic(
            &js_name,
            MessageTypeName::new("sensor_msgs", "JointState"),
            &sensor_subscription(),
        )
        .map_err(|e| anyhow!("topic joint_states: {e:?}"))?;
    let js_sub = node
        .create_subscription::<JointState>(&js_topic, Some(sensor_subscription()))
        .map_err(|e| anyhow!("subscription joint_states: {e:?}"))?;
    let pos_topic = node
        .create_topic(
            &resolve("probe/position")?,
            MessageTypeName::new("geometry_msgs", "PointStamped"),
            &reliable_publisher(1000),
        )
        .map_err(|e| anyhow!("topic probe/position: {e:?}"))?;
    let pos_pub = node
        .create_publisher::<PointStamped>(&pos_topic, Some(reliable_publisher(1000)))
        .map_err(|e| anyhow!("publisher probe/position: {e:?}"))?;
    let tf_topic = node
        .create_topic(
            &resolve("/tf")?,
            MessageTypeName::new("tf2_msgs", "TFMessage"),
            &reliable_publisher(100),
        )
        .map_err(|e| anyhow!("topic /tf: {e:?}"))?;
    let tf_pub = node
        .create_publisher::<TFMessage>(&tf_topic, Some(reliable_publisher(100)))
        .map_err(|e| anyhow!("publisher /tf: {e:?}"))?;
    let diag_topic = node
        .create_topic(
            &resolve("/diagnostics")?,
            MessageTypeName::new("diagnostic_msgs", "DiagnosticArray"),
            &reliable_publisher(10),
        )
        .map_err(|e| anyhow!("topic /diagnostics: {e:?}"))?;
    let diag_pub = node
        .create_publisher::<DiagnosticArray>(&diag_topic, Some(reliable_publisher(10)))
        .map_err(|e| anyhow!("publisher /diagnostics: {e:?}"))?;
    let ref_topic = node
        .create_topic(
            &resolve("reference_point")?,
            MessageTypeName::new("geometry_msgs", "PointStamped"),
            &reliable_subscription(100),
        )
        .map_err(|e| anyhow!("topic reference_point: {e:?}"))?;
    let ref_sub = node
        .create_subscription::<PointStamped>(&ref_topic, Some(sensor_subscription()))
        .map_err(|e| anyhow!("subscription reference_point: {e:?}"))?;

    // The Spinner serves parameters and discovery; it must be polled.
    let spinner = node
        .spinner()
        .map_err(|e| anyhow!("cannot create the spinner: {e:?}"))?;
    let spin_thread = std::thread::Builder::new()
        .name("spinner".into())
        .spawn(move || {
            if let Err(e) = futures::executor::block_on(spinner.spin()) {
                log::error!("spinner stopped: {e:?}");
            }
        })
        .context("cannot start the spinner thread")?;

    {
        let tx = events_tx.clone();
        let period = Duration::from_secs_f64(cfg.diagnostics_period);
        std::thread::Builder::new()
            .name("ticker".into())
            .spawn(move || loop {
                std::thread::sleep(period);
                if tx.send_blocking(Event::Tick).is_err() {
                    break;
                }
            })
            .context("cannot start the timer thread")?;
    }

    log::info!(
        "{hardware_id}: domain {domain_id}, calibration {}, joint_states {}, probe/position in frame `{}`",
        cfg.calibration_file.display(),
        js_name.to_dds_name("rt", &NodeName::new(&ns, &name).map_err(|e| anyhow!("{e:?}"))?, ""),
        cfg.base_frame
    );

    let mut live = Live {
        matcher: JointMatcher::new(&cfg.joint_names)?,
        refcheck: ReferenceChecker::new(&cfg.reference_frame),
        throttle: Throttle::new(cfg.warn_period),
        joints_in: InputStats::default(),
        refs_in: InputStats::default(),
        publish_failures: 0,
        window_rejected_base: 0,
        cfg,
        cal,
    };
    live.joints_in.roll(now_s());
    live.refs_in.roll(now_s());

    let js_topic_name = "joint_states";
    let result: anyhow::Result<()> = futures::executor::block_on(async {
        let js_stream = js_sub.async_stream();
        let ref_stream = ref_sub.async_stream();
        let events = events_rx.clone();
        futures::pin_mut!(js_stream, ref_stream, events);
        loop {
            futures::select_biased! {
                m = js_stream.select_next_some() => match m {
                    Ok((js, _info)) => {
                        if let Some((stamp, point)) = live.on_joint_state(&js, js_topic_name) {
                            let header = Header { stamp, frame_id: live.cfg.base_frame.clone() };
                            if pos_pub.publish(PointStamped { header: header.clone(), point }).is_err() {
                                live.publish_failures += 1;
                            }
                            if live.cfg.publish_tf {
                                let tf = TFMessage { transforms: vec![TransformStamped {
                                    header,
                                    child_frame_id: live.cfg.probe_frame.clone(),
                                    transform: Transform {
                                        translation: Vector3 { x: point.x, y: point.y, z: point.z },
                                        rotation: Default::default(),
                                    },
                                }]};
                                if tf_pub.publish(tf).is_err() {
                                    live.publish_failures += 1;
                                }
                            }
                        }
                    }
                    Err(e) => log::warn!("joint_states: cannot read a sample: {e:?}"),
                },
                m = ref_stream.select_next_some() => match m {
                    Ok((p, _info)) => match live.refcheck.check(&p) {
                        Ok((stamp, _point)) => live.refs_in.accept(now_s(), stamp.as_secs_f64()),
                        Err(r) => {
                            live.refs_in.reject(r.reason);
                            live.warn_rejection("reference_point", &r);
                        }
                    },
                    Err(e) => log::warn!("reference_point: cannot read a sample: {e:?}"),
                },
                ev = events.next() => match ev {
                    Some(Event::Tick) => {
                        let d = live.diagnostics(&hardware_id);
                        if diag_pub.publish(d).is_err() {
                            live.publish_failures += 1;
                        }
                    }
                    Some(Event::Shutdown) | None => {
                        log::info!("shutting down");
                        return Ok(());
                    }
                },
            }
        }
    });
    drop(node); // stops the spinner
    drop(events_tx);
    let _ = spin_thread.join();
    result
}
