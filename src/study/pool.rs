//! The learners' worker pool: a fixed number of threads taking jobs from one queue, so that
//! however many people answer at once, never more learners compute than there are workers.
//! A job is a participant's index and how urgent it is; what it does is the caller's.
//!
//! Three kinds of job, taken in this order: an urgent one (someone waits for their next query
//! from an open learner), an opening one (someone waits for a learner to be opened: a new
//! session, or a participant taken over from a server that died, which replays their answers —
//! a burst of them must not hold up everyone else's next query), and a background one (logging
//! answers a scorer has scored, which nobody waits for).

use crate::serve::api::lock;
use anyhow::{Context, Result};
use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex};

/// How urgent a job is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Urgency {
    /// Someone waits for it.
    Now,
    /// Someone waits for it, but it opens a learner: run it when no urgent job is queued.
    Opening,
    /// Nobody waits: run it when no other job is queued.
    Background,
}

#[derive(Default)]
struct Jobs {
    now: VecDeque<usize>,
    opening: VecDeque<usize>,
    background: VecDeque<usize>,
    closed: bool,
}

impl Jobs {
    /// The queue of jobs of `urgency`.
    fn of(&mut self, urgency: Urgency) -> &mut VecDeque<usize> {
        match urgency {
            Urgency::Now => &mut self.now,
            Urgency::Opening => &mut self.opening,
            Urgency::Background => &mut self.background,
        }
    }

    /// The next job, the most urgent first.
    fn next(&mut self) -> Option<(usize, Urgency)> {
        [Urgency::Now, Urgency::Opening, Urgency::Background]
            .into_iter()
            .find_map(|urgency| self.of(urgency).pop_front().map(|index| (index, urgency)))
    }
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
    /// Queues participant `index`'s job. A job already queued at the same urgency is not
    /// queued twice (one run does all there is to do).
    pub fn send(&self, index: usize, urgency: Urgency) {
        let (jobs, ready) = &*self.shared;
        let mut jobs = lock(jobs);
        let queue = jobs.of(urgency);
        if !queue.contains(&index) {
            queue.push_back(index);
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
/// queue: the most urgent kind first, each kind in the order sent.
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
                        if let Some(next) = jobs.next() {
                            break Some(next);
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
        queue.send(4, Urgency::Opening);
        queue.send(3, Urgency::Now);
        queue.send(3, Urgency::Now);
        drop(held);
        while lock(&order).len() < 5 {
            std::thread::sleep(Duration::from_millis(5));
        }
        std::thread::sleep(Duration::from_millis(30));
        assert_eq!(
            *lock(&order),
            vec![
                (0, Urgency::Now),
                (3, Urgency::Now),
                (4, Urgency::Opening),
                (1, Urgency::Background),
                (2, Urgency::Background)
            ]
        );
    }
}
