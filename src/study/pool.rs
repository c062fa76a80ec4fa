//! The learners' worker pool: a fixed number of threads taking jobs from one queue, so that
//! however many people answer at once, never more learners compute than there are workers.
//! A job is a participant's index and how urgent it is; what it does is the caller's.
//!
//! Two kinds of job, each with workers of its own: an urgent one (someone waits for their next
//! query) runs on a worker of normal priority; a background one (scoring an answer for the
//! report, which nobody waits for) on a worker at the lowest CPU priority (`nice` 19 on Linux),
//! so that scoring takes only the CPU time that no urgent work wants — in this server or in any
//! other process on the machine, such as a second server of the same study.

use crate::serve::api::lock;
use anyhow::{Context, Result};
use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex};

/// How urgent a job is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Urgency {
    /// Someone waits for it.
    Now,
    /// Nobody waits: run it when no urgent job is queued.
    Background,
}

#[derive(Default)]
struct Jobs {
    now: VecDeque<usize>,
    background: VecDeque<usize>,
    closed: bool,
}

/// The pool's queue: send it jobs; the workers stop once the last handle is dropped.
pub struct Queue {
    shared: Arc<(Mutex<Jobs>, Condvar)>,
    /// Handles alive: the last one dropped closes the queue.
    handles: Arc<()>,
}

impl Clone for Queue {
    fn clone(&self) -> Self {
        Queue {
            shared: Arc::clone(&self.shared),
            handles: Arc::clone(&self.handles),
        }
    }
}

impl Queue {
    /// Queues participant `index`'s job. A job already queued at the same or a higher urgency
    /// is not queued twice (one run does all there is to do).
    pub fn send(&self, index: usize, urgency: Urgency) {
        let (jobs, ready) = &*self.shared;
        let mut jobs = lock(jobs);
        let queued = jobs.now.contains(&index)
            || (urgency == Urgency::Background && jobs.background.contains(&index));
        if !queued {
            match urgency {
                Urgency::Now => jobs.now.push_back(index),
                Urgency::Background => jobs.background.push_back(index),
            }
            // Both kinds of worker wait on the one condition: wake them all, the right one
            // takes the job.
            ready.notify_all();
        }
    }
}

/// Lowers the calling thread's CPU priority to the lowest (`nice` 19); where that is not
/// possible, the thread runs at its priority as it is.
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
            tracing::debug!("cannot lower a scoring worker's CPU priority");
        }
    }
}

impl Drop for Queue {
    fn drop(&mut self) {
        if Arc::strong_count(&self.handles) == 1 {
            let (jobs, ready) = &*self.shared;
            lock(jobs).closed = true;
            ready.notify_all();
        }
    }
}

/// Starts `workers` threads running `job(index, Urgency::Now)` for every urgent job sent on the
/// returned queue, and `workers` more, at the lowest CPU priority, running
/// `job(index, Urgency::Background)` for every background one; each kind in the order sent.
pub fn start(
    workers: usize,
    job: impl Fn(usize, Urgency) + Send + Sync + 'static,
) -> Result<Queue> {
    let shared = Arc::new((Mutex::new(Jobs::default()), Condvar::new()));
    let job = Arc::new(job);
    for (urgency, name) in [
        (Urgency::Now, "learner"),
        (Urgency::Background, "learner-bg"),
    ] {
        for worker in 0..workers.max(1) {
            let (shared, job) = (Arc::clone(&shared), Arc::clone(&job));
            std::thread::Builder::new()
                .name(format!("{name}-{worker}"))
                .spawn(move || {
                    if urgency == Urgency::Background {
                        lowest_cpu_priority();
                    }
                    loop {
                        // The lock is held only to take the next job, not while it runs.
                        let next = {
                            let (jobs, ready) = &*shared;
                            let mut jobs = lock(jobs);
                            loop {
                                let queue = match urgency {
                                    Urgency::Now => &mut jobs.now,
                                    Urgency::Background => &mut jobs.background,
                                };
                                if let Some(index) = queue.pop_front() {
                                    break Some(index);
                                }
                                if jobs.closed {
                                    break None;
                                }
                                jobs = ready.wait(jobs).unwrap_or_else(|e| e.into_inner());
                            }
                        };
                        let Some(index) = next else { return };
                        job(index, urgency);
                    }
                })
                .context("cannot start a worker thread")?;
        }
    }
    Ok(Queue {
        shared,
        handles: Arc::new(()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::time::Duration;

    #[test]
    fn never_more_jobs_at_once_than_workers() {
        let running = Arc::new(AtomicUsize::new(0));
        let most = Arc::new(AtomicUsize::new(0));
        let done = Arc::new(AtomicUsize::new(0));
        let (r, m, d) = (Arc::clone(&running), Arc::clone(&most), Arc::clone(&done));
        let queue = start(2, move |_, _| {
            let now = r.fetch_add(1, Ordering::SeqCst) + 1;
            m.fetch_max(now, Ordering::SeqCst);
            std::thread::sleep(Duration::from_millis(20));
            r.fetch_sub(1, Ordering::SeqCst);
            d.fetch_add(1, Ordering::SeqCst);
        })
        .expect("the pool starts");
        for index in 0..12 {
            queue.send(index, Urgency::Now);
        }
        while done.load(Ordering::SeqCst) < 12 {
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(
            most.load(Ordering::SeqCst),
            2,
            "both workers busy, never a third"
        );
    }

    #[test]
    fn each_kind_runs_on_its_own_workers_and_none_is_queued_twice() {
        let order = Arc::new(Mutex::new(Vec::new()));
        let gate = Arc::new(Mutex::new(()));
        let held = lock(&gate);
        let (o, g) = (Arc::clone(&order), Arc::clone(&gate));
        let queue = start(1, move |index, urgency| {
            drop(lock(&g));
            let thread = std::thread::current().name().unwrap_or("").to_string();
            lock(&o).push((index, urgency, thread));
        })
        .expect("the pool starts");
        // Each kind's one worker takes its first job and waits at the gate while the rest
        // are queued.
        queue.send(0, Urgency::Now);
        queue.send(1, Urgency::Background);
        std::thread::sleep(Duration::from_millis(50));
        queue.send(2, Urgency::Background);
        queue.send(2, Urgency::Background);
        queue.send(3, Urgency::Now);
        queue.send(3, Urgency::Now);
        drop(held);
        while lock(&order).len() < 4 {
            std::thread::sleep(Duration::from_millis(5));
        }
        std::thread::sleep(Duration::from_millis(30));
        let order = lock(&order);
        let of = |urgency: Urgency| -> Vec<(usize, String)> {
            order
                .iter()
                .filter(|(_, u, _)| *u == urgency)
                .map(|(i, _, t)| (*i, t.clone()))
                .collect()
        };
        assert_eq!(
            of(Urgency::Now),
            vec![(0, "learner-0".to_string()), (3, "learner-0".to_string())]
        );
        assert_eq!(
            of(Urgency::Background),
            vec![
                (1, "learner-bg-0".to_string()),
                (2, "learner-bg-0".to_string())
            ]
        );
        assert_eq!(order.len(), 4, "no job twice");
    }
}
