//! Running the session's calibration job off the message path: a worker thread at a lower
//! priority ([`armcmm::live::session::CalibrationJob::run`]); progress and the result come
//! back to the message loop as events.

use super::Event;
use armcmm::live::session::CalibrationJob;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// Starts `job` on its own thread. Progress lines go to `tx`; the result follows as
/// [`Event::CalibrationDone`]. Setting `cancel` stops it at the next step.
pub fn spawn(
    job: CalibrationJob,
    tx: async_channel::Sender<Event>,
    cancel: Arc<AtomicBool>,
) -> std::io::Result<()> {
    std::thread::Builder::new()
        .name("calibrate".into())
        .spawn(move || {
            lower_priority();
            let result = job.run(&cancel, |line| {
                let _ = tx.try_send(Event::CalibrationProgress(line));
            });
            let _ = tx.send_blocking(Event::CalibrationDone(Box::new(result)));
        })
        .map(|_| ())
}

/// Puts this thread under Linux's SCHED_IDLE policy, so the message path wins the CPU
/// while a calibration runs: the calibration gets the cores when the node and everything
/// else of normal priority leave them idle, and waits when they are busy. If the policy
/// is refused, the thread's nice value is at least raised by 10 (at most 19), also when
/// the node itself runs under `nice` (Linux applies both to the calling thread only).
fn lower_priority() {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: plain syscalls on the calling thread (its id, its errno) and a pointer
        // to a local `sched_param` that outlives the call; no memory is shared.
        let rc = unsafe {
            let tid = libc::gettid() as libc::id_t;
            *libc::__errno_location() = 0;
            let now = libc::getpriority(libc::PRIO_PROCESS, tid);
            let now = if now == -1 && *libc::__errno_location() != 0 {
                0
            } else {
                now
            };
            let niced = libc::setpriority(libc::PRIO_PROCESS, tid, (now + 10).min(19));
            let param = libc::sched_param { sched_priority: 0 };
            (niced, libc::sched_setscheduler(0, libc::SCHED_IDLE, &param))
        };
        match rc {
            (_, 0) => {}
            (0, _) => log::debug!("calibration thread: SCHED_IDLE refused, nice raised by 10"),
            _ => log::debug!("cannot lower the calibration thread's priority"),
        }
    }
}
