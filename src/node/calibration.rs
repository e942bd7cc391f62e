//! `~/calibrate` off the message path: the engine (`armcmm::calib::calibrate`) runs on a
//! worker thread with a snapshot of the control points; progress and the result come back
//! to the message loop as events. One calibration at a time.

use super::Event;
use armcmm::calib::{self, Options, Progress, Report};
use armcmm::{CalibrationFile, ControlPoint};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The finished job, handed back to the message loop.
pub struct Done {
    pub start: CalibrationFile,
    pub points: Vec<ControlPoint>,
    pub result: armcmm::Result<Report>,
    pub elapsed: Duration,
}

/// Starts a calibration of `start` over `points` on its own thread. Progress lines go to
/// `tx` at most every 0.5 s; the result follows as [`Event::CalibrationDone`]. Setting
/// `cancel` stops it at the next step.
pub fn spawn(
    start: CalibrationFile,
    points: Vec<ControlPoint>,
    opts: Options,
    tx: async_channel::Sender<Event>,
    cancel: Arc<AtomicBool>,
) -> std::io::Result<()> {
    std::thread::Builder::new()
        .name("calibrate".into())
        .spawn(move || {
            lower_priority();
            let t0 = Instant::now();
            let mut last = Instant::now() - Duration::from_secs(1);
            let mut progress = |p: &Progress| {
                if last.elapsed() >= Duration::from_millis(500) {
                    last = Instant::now();
                    let line = format!(
                        "{:?}: step {}/{}, rms {:.3} um, {} evaluations, {:.1} s",
                        p.stage,
                        p.step,
                        p.max_steps,
                        p.rms * 1e6,
                        p.evaluations,
                        t0.elapsed().as_secs_f64()
                    );
                    let _ = tx.try_send(Event::CalibrationProgress(line));
                }
                !cancel.load(Ordering::Relaxed)
            };
            let result = calib::calibrate(&start, &points, &opts, &mut progress);
            let _ = tx.send_blocking(Event::CalibrationDone(Box::new(Done {
                start,
                points,
                result,
                elapsed: t0.elapsed(),
            })));
        })
        .map(|_| ())
}

/// Lowers this thread's scheduling priority (nice 10) so the message path wins the CPU
/// while a calibration runs (Linux applies `setpriority` to the calling thread only).
fn lower_priority() {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: plain syscalls on the calling thread's id; no memory is shared.
        let rc = unsafe {
            let tid = libc::gettid();
            libc::setpriority(libc::PRIO_PROCESS, tid as libc::id_t, 10)
        };
        if rc != 0 {
            log::debug!("cannot lower the calibration thread's priority");
        }
    }
}
