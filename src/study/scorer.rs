//! The study's scorers: threads at the lowest CPU priority (`nice` 19 on Linux) that evaluate
//! each answer's learned goal for the report. Nobody waits for that evaluation, and it is most
//! of an answer's CPU time, so it takes only the time no query wants, in this server or in any
//! other process on the machine (a second server of the same study, say). A scorer holds no
//! participant's lock while it works, so a participant's next answer never waits behind it;
//! it hands each scored answer back (`scored(index)`), and the learners' pool logs it.

use crate::serve::api::lock;
use anyhow::{Context, Result};
use gem_driver::Scoring;
use std::sync::mpsc::{self, Sender};
use std::sync::{Arc, Mutex};

/// The scorers' queue: send it answers to score; the scorers stop once it is dropped.
pub struct Scorers {
    queue: Sender<(usize, Arc<Scoring>)>,
}

impl Scorers {
    /// Queues participant `index`'s `scoring`, scored in the order sent.
    pub fn send(&self, index: usize, scoring: Arc<Scoring>) {
        // The scorers outlive every sender but at shutdown: then nothing is left to score.
        let _ = self.queue.send((index, scoring));
    }
}

/// Starts `threads` scorers, each running `scored(index)` after scoring participant `index`'s
/// answer.
pub fn start(threads: usize, scored: impl Fn(usize) + Send + Sync + 'static) -> Result<Scorers> {
    let (queue, received) = mpsc::channel::<(usize, Arc<Scoring>)>();
    let received = Arc::new(Mutex::new(received));
    let scored = Arc::new(scored);
    for scorer in 0..threads.max(1) {
        let (received, scored) = (Arc::clone(&received), Arc::clone(&scored));
        std::thread::Builder::new()
            .name(format!("scorer-{scorer}"))
            .spawn(move || {
                lowest_cpu_priority();
                loop {
                    // Held only by scorers, while one waits for the next answer.
                    let next = lock(&received).recv();
                    let Ok((index, scoring)) = next else { return };
                    scoring.run();
                    scored(index);
                }
            })
            .context("cannot start a scoring thread")?;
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
