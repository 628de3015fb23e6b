//! The semantic channel off the control tick.
//!
//! YOLOv8n takes about 0.4 s a frame with tract at 640 x 640 on a small CPU; the
//! tick is 50 ms. So the detector runs at its own rate and the tick only trades
//! frames and results with it, never waiting:
//!
//! - each tick *offers* its frame; a frame still pending when a newer one comes is
//!   dropped (the detector always works on the newest frame);
//! - each tick *takes* the newest result not taken before, if it is fresh: its frame
//!   stamp at most `max_age_s` before the tick's frame stamp (frame stamps, not the
//!   wall clock, as everywhere in the controller). A taken result goes to
//!   `Controller::set_detections`, whose fusion applies its own age gate.
//!
//! Two implementations of [`SemanticChannel`]:
//! - [`BackgroundDetector`]: the detector on its own thread (the robot, `hansel
//!   run --detector`). The tick side uses `try_lock` only: if the worker holds the
//!   lock at that instant (it does so for a copy of a result, microseconds), the tick
//!   skips the trade rather than wait.
//! - [`ScheduledDetector`]: the same rule in simulated time, for reproducible
//!   campaigns: the detector runs on every k-th tick on which no run is in flight
//!   (one simulated worker), and its result becomes visible L ticks later. With
//!   k = 1 and L = 8 it behaves like tract at 640 here (0.4 s a frame).

use std::collections::VecDeque;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError, TryLockError};
use std::thread::JoinHandle;

use hansel_core::{Detections, Detector, RgbdFrame, Stamp};
use serde::Serialize;

use crate::error::{DetectError, Result};

/// The default freshness limit of a result, seconds between its frame's stamp and the
/// tick's (six 50 ms ticks).
pub const DEFAULT_MAX_AGE_S: f64 = 0.3;

/// Counts of what happened on a channel.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ChannelStats {
    /// Frames offered by the tick.
    pub offered: u64,
    /// Frames the detector ran on.
    pub started: u64,
    /// Frames replaced by a newer one before the detector took them (or skipped
    /// because the channel was busy at that instant).
    pub dropped: u64,
    /// Results published.
    pub completed: u64,
    /// Runs that returned an error (or panicked).
    pub failed: u64,
    /// Results taken by the tick.
    pub taken: u64,
    /// Newest results the tick did not take because they were older than the limit.
    pub stale: u64,
    /// The last error, if any.
    pub last_error: Option<String>,
}

/// The tick's side of a detector running at its own rate.
pub trait SemanticChannel {
    /// Hands the tick's frame to the detector; never waits.
    fn offer(&mut self, frame: &RgbdFrame);
    /// The newest result not taken before, if its frame stamp is at most the age
    /// limit before `now` (and not after it); never waits.
    fn take_fresh(&mut self, now: Stamp) -> Option<Detections>;
    fn stats(&self) -> ChannelStats;
}

fn is_fresh(now: Stamp, result: Stamp, max_age_s: f64) -> bool {
    let age = now.secs_since(result);
    (0.0..=max_age_s + 1e-9).contains(&age)
}

fn check_age(max_age_s: f64) -> Result<()> {
    if max_age_s.is_finite() && max_age_s >= 0.0 {
        Ok(())
    } else {
        Err(DetectError::Config(format!(
            "maximum result age {max_age_s} s must be finite and not negative"
        )))
    }
}

#[derive(Default)]
struct State {
    pending: Option<RgbdFrame>,
    /// Frame buffers to reuse (so that offering does not allocate once warm).
    spare: Vec<RgbdFrame>,
    /// The newest result and its sequence number (1, 2, ...).
    result: Option<(u64, Detections)>,
    stop: bool,
    stats: ChannelStats,
}

struct Shared {
    state: Mutex<State>,
    wake: Condvar,
}

fn lock(m: &Mutex<State>) -> MutexGuard<'_, State> {
    // A panic inside the detector is caught; this only guards against one elsewhere.
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

fn try_lock(m: &Mutex<State>) -> Option<MutexGuard<'_, State>> {
    match m.try_lock() {
        Ok(g) => Some(g),
        Err(TryLockError::Poisoned(p)) => Some(p.into_inner()),
        Err(TryLockError::WouldBlock) => None,
    }
}

/// A detector on its own thread: the tick offers frames and takes results, never
/// waiting (see the module doc). Dropping it stops the thread after its current run.
pub struct BackgroundDetector {
    shared: Arc<Shared>,
    worker: Option<JoinHandle<()>>,
    max_age_s: f64,
    taken_seq: u64,
    /// A buffer the tick copies into outside the lock.
    buffer: Option<RgbdFrame>,
    /// Frames not handed over because the worker held the lock at that instant.
    skipped: u64,
}

impl BackgroundDetector {
    /// Starts `detector` on a thread named `hansel-detect`.
    pub fn spawn<D>(detector: D, max_age_s: f64) -> Result<BackgroundDetector>
    where
        D: Detector + Send + 'static,
    {
        check_age(max_age_s)?;
        let shared = Arc::new(Shared {
            state: Mutex::new(State::default()),
            wake: Condvar::new(),
        });
        let s = shared.clone();
        let worker = std::thread::Builder::new()
            .name("hansel-detect".into())
            .spawn(move || worker(detector, &s))
            .map_err(DetectError::Thread)?;
        Ok(BackgroundDetector {
            shared,
            worker: Some(worker),
            max_age_s,
            taken_seq: 0,
            buffer: None,
            skipped: 0,
        })
    }

    pub fn max_age_s(&self) -> f64 {
        self.max_age_s
    }

    /// True while a frame is pending or being detected (for tests and benchmarks;
    /// waits for the lock).
    pub fn is_busy(&self) -> bool {
        let st = lock(&self.shared.state);
        st.pending.is_some() || st.stats.started > st.stats.completed + st.stats.failed
    }

    /// Waits until more than `runs` runs have ended (published or failed), or the
    /// timeout passes; returns the counts. For tests and tools that want to wait (the
    /// tick never calls it).
    pub fn wait_runs(&self, runs: u64, timeout: std::time::Duration) -> ChannelStats {
        let deadline = std::time::Instant::now() + timeout;
        let mut st = lock(&self.shared.state);
        loop {
            let now = std::time::Instant::now();
            if st.stats.completed + st.stats.failed > runs || now >= deadline {
                let mut stats = st.stats.clone();
                stats.offered += self.skipped;
                stats.dropped += self.skipped;
                return stats;
            }
            st = self
                .shared
                .wake
                .wait_timeout(st, deadline - now)
                .unwrap_or_else(PoisonError::into_inner)
                .0;
        }
    }
}

fn worker<D: Detector>(mut detector: D, shared: &Shared) {
    loop {
        let frame = {
            let mut st = lock(&shared.state);
            loop {
                if st.stop {
                    return;
                }
                if let Some(f) = st.pending.take() {
                    st.stats.started += 1;
                    break f;
                }
                st = shared.wake.wait(st).unwrap_or_else(PoisonError::into_inner);
            }
        };
        let r = catch_unwind(AssertUnwindSafe(|| detector.detect(&frame)));
        let mut st = lock(&shared.state);
        match r {
            Ok(Ok(d)) => {
                let seq = st.result.as_ref().map_or(0, |r| r.0) + 1;
                st.result = Some((seq, d));
                st.stats.completed += 1;
            }
            Ok(Err(e)) => {
                st.stats.failed += 1;
                st.stats.last_error = Some(e.to_string());
            }
            Err(_) => {
                st.stats.failed += 1;
                st.stats.last_error = Some("the detector panicked".into());
            }
        }
        if st.spare.len() < 2 {
            st.spare.push(frame);
        }
        drop(st);
        shared.wake.notify_all();
    }
}

impl SemanticChannel for BackgroundDetector {
    fn offer(&mut self, frame: &RgbdFrame) {
        let mut buf = match self.buffer.take() {
            Some(b) => b,
            None => try_lock(&self.shared.state)
                .and_then(|mut st| st.spare.pop())
                .unwrap_or_default(),
        };
        // The copy (about 2 MB at 640 x 480) happens outside the lock.
        buf.clone_from(frame);
        let Some(mut st) = try_lock(&self.shared.state) else {
            self.buffer = Some(buf);
            self.skipped += 1;
            return;
        };
        st.stats.offered += 1;
        if let Some(old) = st.pending.replace(buf) {
            st.stats.dropped += 1;
            self.buffer = Some(old);
        }
        drop(st);
        self.shared.wake.notify_all();
    }

    fn take_fresh(&mut self, now: Stamp) -> Option<Detections> {
        let mut st = try_lock(&self.shared.state)?;
        let (seq, d) = st.result.as_ref()?;
        if *seq <= self.taken_seq {
            return None;
        }
        let seq = *seq;
        if !is_fresh(now, d.stamp, self.max_age_s) {
            self.taken_seq = seq;
            st.stats.stale += 1;
            return None;
        }
        let d = d.clone();
        self.taken_seq = seq;
        st.stats.taken += 1;
        Some(d)
    }

    fn stats(&self) -> ChannelStats {
        let mut stats = lock(&self.shared.state).stats.clone();
        stats.offered += self.skipped;
        stats.dropped += self.skipped;
        stats
    }
}

impl Drop for BackgroundDetector {
    fn drop(&mut self) {
        lock(&self.shared.state).stop = true;
        self.shared.wake.notify_all();
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

/// The channel in simulated time: the detector runs synchronously on every
/// `every`-th tick on which no run is in flight, and its result becomes visible
/// `latency_ticks` ticks later (0: on the same tick). Everything depends on the tick
/// count only, so a campaign stays reproducible whatever the machine.
pub struct ScheduledDetector<D> {
    detector: D,
    every: u32,
    latency_ticks: u32,
    max_age_s: f64,
    tick: u64,
    in_flight: VecDeque<(u64, Detections)>,
    result: Option<(u64, Detections)>,
    seq: u64,
    taken_seq: u64,
    stats: ChannelStats,
}

impl<D: Detector> ScheduledDetector<D> {
    pub fn new(
        detector: D,
        every: u32,
        latency_ticks: u32,
        max_age_s: f64,
    ) -> Result<ScheduledDetector<D>> {
        check_age(max_age_s)?;
        if every == 0 {
            return Err(DetectError::Config(
                "run every 0 ticks: must be at least 1".into(),
            ));
        }
        Ok(ScheduledDetector {
            detector,
            every,
            latency_ticks,
            max_age_s,
            tick: 0,
            in_flight: VecDeque::new(),
            result: None,
            seq: 0,
            taken_seq: 0,
            stats: ChannelStats::default(),
        })
    }

    pub fn detector(&self) -> &D {
        &self.detector
    }

    /// Makes the results due by tick `t` visible.
    fn promote(&mut self, t: u64) {
        while self.in_flight.front().is_some_and(|(at, _)| *at <= t) {
            if let Some((_, d)) = self.in_flight.pop_front() {
                self.seq += 1;
                self.stats.completed += 1;
                self.result = Some((self.seq, d));
            }
        }
    }
}

impl<D: Detector> SemanticChannel for ScheduledDetector<D> {
    fn offer(&mut self, frame: &RgbdFrame) {
        let t = self.tick;
        self.tick += 1;
        self.stats.offered += 1;
        // A run that ends on this tick frees the (simulated) worker for this frame.
        self.promote(t);
        if t.is_multiple_of(self.every as u64) && self.in_flight.is_empty() {
            self.stats.started += 1;
            match self.detector.detect(frame) {
                Ok(d) => self.in_flight.push_back((t + self.latency_ticks as u64, d)),
                Err(e) => {
                    self.stats.failed += 1;
                    self.stats.last_error = Some(e.to_string());
                }
            }
            self.promote(t);
        } else {
            self.stats.dropped += 1;
        }
    }

    fn take_fresh(&mut self, now: Stamp) -> Option<Detections> {
        let (seq, d) = self.result.as_ref()?;
        if *seq <= self.taken_seq {
            return None;
        }
        self.taken_seq = *seq;
        if !is_fresh(now, d.stamp, self.max_age_s) {
            self.stats.stale += 1;
            return None;
        }
        self.stats.taken += 1;
        Some(d.clone())
    }

    fn stats(&self) -> ChannelStats {
        self.stats.clone()
    }
}
