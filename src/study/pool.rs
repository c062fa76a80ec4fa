//! The learners' worker pool: a fixed number of threads taking jobs from one queue, so that
//! however many people answer at once, never more learners compute than there are workers.
//! A job is a participant's index; what it does is the caller's.

use crate::serve::api::lock;
use anyhow::{Context, Result};
use std::sync::mpsc::{self, Sender};
use std::sync::{Arc, Mutex};

/// Starts `workers` threads running `job(index)` for every index sent on the returned queue,
/// in the order sent; they stop once every sender is dropped.
pub fn start(workers: usize, job: impl Fn(usize) + Send + Sync + 'static) -> Result<Sender<usize>> {
    let (queue, jobs) = mpsc::channel::<usize>();
    let (jobs, job) = (Arc::new(Mutex::new(jobs)), Arc::new(job));
    for worker in 0..workers.max(1) {
        let (jobs, job) = (Arc::clone(&jobs), Arc::clone(&job));
        std::thread::Builder::new()
            .name(format!("learner-{worker}"))
            .spawn(move || loop {
                // The lock is held only to take the next job, not while it runs.
                let next = lock(&jobs).recv();
                let Ok(index) = next else { return };
                job(index);
            })
            .context("cannot start a worker thread")?;
    }
    Ok(queue)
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
        let queue = start(2, move |_| {
            let now = r.fetch_add(1, Ordering::SeqCst) + 1;
            m.fetch_max(now, Ordering::SeqCst);
            std::thread::sleep(Duration::from_millis(20));
            r.fetch_sub(1, Ordering::SeqCst);
            d.fetch_add(1, Ordering::SeqCst);
        })
        .expect("the pool starts");
        for index in 0..12 {
            queue.send(index).expect("queued");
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
}
