//! The learners' worker pool: a fixed number of threads taking jobs from one queue, so that
//! however many people answer at once, never more learners compute than there are workers.
//! A job is a participant's index and how urgent it is; what it does is the caller's.
//!
//! Two kinds of job: an urgent one (someone waits for their next query) is always taken before
//! a background one (logging answers a scorer has scored, which nobody waits for).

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
            ready.notify_one();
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

/// Starts `workers` threads running `job(index, urgency)` for every job sent on the returned
/// queue: urgent ones first, each kind in the order sent.
pub fn start(
    workers: usize,
    job: impl Fn(usize, Urgency) + Send + Sync + 'static,
) -> Result<Queue> {
    let shared = Arc::new((Mutex::new(Jobs::default()), Condvar::new()));
    let job = Arc::new(job);
    for worker in 0..workers.max(1) {
        let (shared, job) = (Arc::clone(&shared), Arc::clone(&job));
        std::thread::Builder::new()
            .name(format!("learner-{worker}"))
            .spawn(move || loop {
                // The lock is held only to take the next job, not while it runs.
                let next = {
                    let (jobs, ready) = &*shared;
                    let mut jobs = lock(jobs);
                    loop {
                        if let Some(index) = jobs.now.pop_front() {
                            break Some((index, Urgency::Now));
                        }
                        if let Some(index) = jobs.background.pop_front() {
                            break Some((index, Urgency::Background));
                        }
                        if jobs.closed {
                            break None;
                        }
                        jobs = ready.wait(jobs).unwrap_or_else(|e| e.into_inner());
                    }
                };
                let Some((index, urgency)) = next else { return };
                job(index, urgency);
            })
            .context("cannot start a worker thread")?;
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
    fn urgent_jobs_go_first_and_none_is_queued_twice() {
        let order = Arc::new(Mutex::new(Vec::new()));
        let gate = Arc::new(Mutex::new(()));
        let held = lock(&gate);
        let (o, g) = (Arc::clone(&order), Arc::clone(&gate));
        let queue = start(1, move |index, urgency| {
            drop(lock(&g));
            lock(&o).push((index, urgency));
        })
        .expect("the pool starts");
        // The one worker takes job 0 and waits at the gate while the rest are queued.
        queue.send(0, Urgency::Now);
        std::thread::sleep(Duration::from_millis(50));
        queue.send(1, Urgency::Background);
        queue.send(2, Urgency::Background);
        queue.send(2, Urgency::Background);
        queue.send(3, Urgency::Now);
        queue.send(3, Urgency::Now);
        drop(held);
        while lock(&order).len() < 4 {
            std::thread::sleep(Duration::from_millis(5));
        }
        std::thread::sleep(Duration::from_millis(30));
        assert_eq!(
            *lock(&order),
            vec![
                (0, Urgency::Now),
                (3, Urgency::Now),
                (1, Urgency::Background),
                (2, Urgency::Background)
            ]
        );
    }
}
