//! Threads of their own for the study's work that no query waits for, so that a learner worker
//! is never held up by it: the scorers, at the lowest CPU priority (`nice` 19 on Linux), for
//! each answer's evaluation for the report (most of an answer's CPU time), which then takes
//! only the CPU time no query wants, in this server or in any other process on the machine (a
//! second server of the same study, say); and a finisher, at normal priority, for a finished
//! session's summary and pictures (a participant at the end of their study waits for it). A job
//! holds no lock a query needs while it works; what it produced is taken up by the learners'
//! pool.

use crate::serve::api::lock;
use anyhow::{Context, Result};
use std::sync::mpsc::{self, Sender};
use std::sync::{Arc, Mutex};

/// A job nobody waits for.
type Job = Box<dyn FnOnce() + Send>;

/// A queue of such threads: send it jobs; the threads stop once it is dropped.
pub struct Scorers {
    queue: Sender<Job>,
}

impl Scorers {
    /// Queues `job`, run in the order sent.
    pub fn run(&self, job: impl FnOnce() + Send + 'static) {
        // The scorers outlive every sender but at shutdown: then nothing is left to do.
        let _ = self.queue.send(Box::new(job));
    }
}

/// Starts `threads` threads named `<name>-<k>`, at the lowest CPU priority if `lowest`.
pub fn start(threads: usize, name: &str, lowest: bool) -> Result<Scorers> {
    let (queue, received) = mpsc::channel::<Job>();
    let received = Arc::new(Mutex::new(received));
    for scorer in 0..threads.max(1) {
        let received = Arc::clone(&received);
        std::thread::Builder::new()
            .name(format!("{name}-{scorer}"))
            .spawn(move || {
                if lowest {
                    lowest_cpu_priority();
                }
                loop {
                    // Held only by scorers, while one waits for the next job.
                    let next = lock(&received).recv();
                    let Ok(job) = next else { return };
                    job();
                }
            })
            .with_context(|| format!("cannot start a {name} thread"))?;
    }
    Ok(Scorers { queue })
}

/// Lowers the calling thread's CPU priority to the lowest (`nice` 19); where that is not
/// possible, the thread runs at the priority it has.
fn lowest_cpu_priority() {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: `gettid` and `setpriority` take and return plain integers; on Linux
        // `PRIO_PROCESS` with a thread id sets that thread's nice value alone.
        let refused = unsafe {
            let tid = libc::gettid();
            libc::setpriority(libc::PRIO_PROCESS, tid as libc::id_t, 19)
        };
        if refused != 0 {
            tracing::debug!("cannot lower a scorer's CPU priority");
        }
    }
}
