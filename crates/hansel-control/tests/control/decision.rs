//! The Decision Layer driven by scripted cue sequences at 20 Hz (stamps 50 ms apart):
//! P1 avoid > P2 follow > P3 two-stage recovery, the grace window, confirmation
//! counting, Stage 1 and Stage 2 timers, the cycle budget, stabilisation and the
//! `naive` and `tuned` variants. Every expected tick index is computed from the
//! profile's parameters, so the tests follow a retuned profile.

use std::f64::consts::PI;

use hansel_control::params::ControlParams;
use hansel_control::{
    Behaviour, Cues, DecisionLayer, Event, FailReason, LineCue, Phase, Plan, Threat,
};
use hansel_core::pose::wrap_angle;
use hansel_core::{Pose2, Stamp, WheelCommand};
use hansel_odometry::LineMap;
use hansel_perception::{LineSource, Side, TrackerMode};

/// The control period.
const DT: f64 = 0.05;

fn stamp(k: usize) -> Stamp {
    Stamp::from_millis(50 * k as i64)
}

/// The number of 50 ms ticks after which `s` seconds have elapsed (the decision layer
/// compares elapsed times with a nanosecond tolerance, so 0.6 s is 12 ticks).
fn ticks(s: f64) -> usize {
    (s / DT - 1e-6).ceil().max(0.0) as usize
}

fn profile(name: &str) -> ControlParams {
    ControlParams::load(name).unwrap_or_else(|e| panic!("profile {name}: {e}"))
}

// ---- cues

/// A clear line: near mask, error `e`, passes the confirmation test.
fn line(e: f64) -> LineCue {
    LineCue {
        source: LineSource::Near,
        error: Some(e),
        confirming: true,
        confirming_corner: false,
        incoming_in_view: false,
        ends_in_view: false,
        candidate: true,
        exit: None,
        pursuit: None,
        approach: None,
        runs_left: None,
        beyond: None,
        on_driven_line: false,
        against_course: false,
    }
}

/// A confirming frame with the line centred.
fn confirming() -> LineCue {
    line(0.0)
}

/// The line in view (near mask) but failing the confirmation test, and too small to
/// be a candidate.
fn seen() -> LineCue {
    LineCue {
        source: LineSource::Near,
        error: Some(0.1),
        confirming: false,
        confirming_corner: false,
        incoming_in_view: false,
        ends_in_view: false,
        candidate: false,
        exit: None,
        pursuit: None,
        approach: None,
        runs_left: None,
        beyond: None,
        on_driven_line: false,
        against_course: false,
    }
}

/// A relaxed near blob large enough to be a candidate, not (yet) confirming.
fn candidate() -> LineCue {
    LineCue {
        source: LineSource::Near,
        error: Some(0.1),
        confirming: false,
        confirming_corner: false,
        incoming_in_view: false,
        ends_in_view: false,
        candidate: true,
        exit: None,
        pursuit: None,
        approach: None,
        runs_left: None,
        beyond: None,
        on_driven_line: false,
        against_course: false,
    }
}

fn far(e: f64) -> LineCue {
    LineCue {
        source: LineSource::Far,
        error: Some(e),
        confirming: false,
        confirming_corner: false,
        incoming_in_view: false,
        ends_in_view: false,
        candidate: false,
        exit: None,
        pursuit: None,
        approach: None,
        runs_left: None,
        beyond: None,
        on_driven_line: false,
        against_course: false,
    }
}

fn lost() -> LineCue {
    LineCue::lost()
}

// ---- the script

#[derive(Clone, Debug)]
struct Tick {
    k: usize,
    plan: Plan,
    events: Vec<Event>,
}

impl Tick {
    fn has(&self, f: impl Fn(&Event) -> bool) -> bool {
        self.events.iter().any(f)
    }
    fn behaviour(&self) -> Behaviour {
        self.plan.behaviour
    }
    fn command(&self) -> WheelCommand {
        self.plan.command
    }
}

/// A decision layer, its breadcrumb map and the world the cues describe; the pose,
/// threat and gap side persist until changed.
struct Script {
    d: DecisionLayer,
    map: LineMap,
    next: usize,
    pose: Pose2,
    threat: Option<f64>,
    gap: Option<Side>,
    log: Vec<Tick>,
}

impl Script {
    fn new(p: ControlParams) -> Script {
        let map = LineMap::new(p.breadcrumbs.spacing_m, p.breadcrumbs.capacity).unwrap();
        Script {
            d: DecisionLayer::new(p),
            map,
            next: 0,
            pose: Pose2::IDENTITY,
            threat: None,
            gap: None,
            log: Vec::new(),
        }
    }

    fn load(name: &str) -> Script {
        Script::new(profile(name))
    }

    fn p(&self) -> &ControlParams {
        self.d.params()
    }

    /// One tick at stamp `next * 50 ms`.
    fn tick(&mut self, line: LineCue) -> Tick {
        let cues = Cues {
            stamp: stamp(self.next),
            line,
            threat: self.threat.map(|d| Threat {
                distance_m: d,
                may_pivot: true,
            }),
            gap_side: self.gap,
            pose: self.pose,
        };
        let mut events = Vec::new();
        let plan = self.d.plan(&cues, &mut self.map, &mut events);
        let wheel_max = self.p().line_following.wheel_max;
        assert!(
            plan.command.within(wheel_max),
            "tick {}: command {:?} outside +-{wheel_max}",
            self.next,
            plan.command
        );
        let t = Tick {
            k: self.next,
            plan,
            events,
        };
        self.log.push(t.clone());
        self.next += 1;
        t
    }

    fn run(&mut self, n: usize, line: LineCue) -> Vec<Tick> {
        (0..n).map(|_| self.tick(line)).collect()
    }

    /// Ticks on `line` until an event matches `f`; that tick. Panics after `max` ticks.
    fn run_until(&mut self, line: LineCue, max: usize, f: impl Fn(&Event) -> bool) -> Tick {
        for _ in 0..max {
            let t = self.tick(line);
            if t.has(&f) {
                return t;
            }
        }
        panic!(
            "no matching event within {max} ticks; last events: {:?}",
            self.log.iter().rev().take(3).collect::<Vec<_>>()
        );
    }

    /// Follows for a second with error `e`, then loses the line; asserts the grace
    /// window and returns the tick of `LineLost` (which is also Stage 1's start).
    fn follow_then_lose(&mut self, e: f64) -> usize {
        // A profile with the start search holds its first frames of the line.
        let r = &self.p().recovery;
        let start = if r.acquire_heading_limit_deg > 0.0 {
            r.acquire_frames as usize
        } else {
            0
        };
        for t in self.run(20, line(e)) {
            let searching = t.k < start && t.behaviour() == Behaviour::Acquire;
            assert!(t.behaviour() == Behaviour::Follow || searching, "{t:?}");
        }
        let k0 = self.next;
        let g = ticks(self.p().recovery.grace_s);
        let t = self.run_until(lost(), g + 1, |e| matches!(e, Event::LineLost { .. }));
        assert_eq!(
            t.k,
            k0 + g,
            "LineLost {g} ticks after the first absent frame"
        );
        assert!(t.has(|e| matches!(e, Event::Stage1Started { cycle: 0, .. })));
        assert_eq!(t.behaviour(), Behaviour::Spin);
        t.k
    }

    /// The first tick at or after `from` with an event matching `f`.
    fn first(&self, from: usize, f: impl Fn(&Event) -> bool) -> Option<usize> {
        self.log
            .iter()
            .filter(|t| t.k >= from)
            .find(|t| t.has(&f))
            .map(|t| t.k)
    }

    fn count(&self, f: impl Fn(&Event) -> bool) -> usize {
        self.log
            .iter()
            .map(|t| t.events.iter().filter(|e| f(e)).count())
            .sum()
    }
}

/// Ticks of the first Stage 1 after a loss off a straight stretch with the pose
/// standing still: the sweep (tuned), then T_spin.
fn first_stage1_ticks(p: &ControlParams) -> usize {
    let r = &p.recovery;
    let sweep = if r.sweep_deg > 0.0 {
        ticks(r.sweep_s)
    } else {
        0
    };
    sweep + ticks(r.spin_max_s)
}

/// The magnitude of an in-place turn: both wheels equal and opposite.
fn spin_rate(c: WheelCommand) -> f64 {
    assert!(
        (c.left + c.right).abs() < 1e-12,
        "not an in-place turn: {c:?}"
    );
    c.right
}

/// The length of the longest run of consecutive ticks with behaviour `b`.
fn longest_run(ticks: &[Tick], b: Behaviour) -> usize {
    let (mut best, mut cur) = (0, 0);
    for t in ticks {
        cur = if t.behaviour() == b { cur + 1 } else { 0 };
        best = best.max(cur);
    }
    best
}

/// The crumb Stage 2 should pick: nearest to `from` among those farther than `min_m`.
fn expected_target(crumbs: &[Pose2], from: &Pose2, min_m: f64) -> Pose2 {
    *crumbs
        .iter()
        .filter(|c| c.distance_to(from) > min_m)
        .min_by(|a, b| a.distance_to(from).total_cmp(&b.distance_to(from)))
        .expect("a crumb beyond the minimum distance")
}

// =====================================================================================
// Grace window
// =====================================================================================

#[test]
fn a_dropout_shorter_than_the_grace_window_is_bridged() {
    let g = ticks(profile("paper").recovery.grace_s);
    // Every dropout length that stays inside the window.
    for absent in 1..g {
        let mut s = Script::load("paper");
        s.run(20, line(0.2));
        let k0 = s.next;
        let grace = s.run(absent, lost());
        for (i, t) in grace.iter().enumerate() {
            assert_eq!(t.behaviour(), Behaviour::Grace, "absent {absent}: {t:?}");
            // One command for the whole window (what it is, holding the last
            // line-following command or turning toward the line, is the profile's).
            assert_eq!(t.command(), grace[0].command());
            assert_eq!(
                t.has(|e| matches!(e, Event::GraceStarted { .. })),
                i == 0,
                "GraceStarted on the first absent frame only"
            );
        }
        let back = s.tick(line(0.1));
        assert_eq!(back.behaviour(), Behaviour::Follow);
        assert!(back.has(|e| matches!(e, Event::GraceEnded { .. })));
        assert_eq!(s.first(k0, |e| matches!(e, Event::LineLost { .. })), None);
        assert_eq!(s.d.phase(), Phase::Following);
        assert_eq!(s.d.recovery_start(), None);
        assert_eq!(s.d.mode(stamp(s.next)), TrackerMode::Normal);
    }
}

#[test]
fn the_far_mask_alone_keeps_the_line_and_ends_the_grace_window() {
    let mut s = Script::load("paper");
    s.run(20, line(0.0));
    s.run(ticks(s.p().recovery.grace_s) - 1, lost());
    let t = s.tick(far(0.2));
    assert_eq!(t.behaviour(), Behaviour::FollowFar);
    assert!(t.has(|e| matches!(e, Event::GraceEnded { .. })));
    // Far-only for much longer than the window: P2 goes on, no recovery.
    for t in s.run(3 * ticks(s.p().recovery.grace_s), far(-0.1)) {
        assert_eq!(t.behaviour(), Behaviour::FollowFar);
        assert!(t.events.is_empty(), "{t:?}");
    }
}

#[test]
fn absence_for_the_grace_window_declares_loss_and_starts_stage1() {
    let mut s = Script::load("paper");
    s.pose = Pose2::new(0.4, -0.2, 0.3);
    let crumbs_before = s.map.len();
    // follow_then_lose asserts LineLost + Stage1Started at k0 + ticks(grace_s).
    let l = s.follow_then_lose(0.2);
    let g = ticks(s.p().recovery.grace_s);
    let k0 = l - g;
    for t in &s.log[k0..l] {
        assert_eq!(t.behaviour(), Behaviour::Grace, "{t:?}");
        assert!(!t.has(|e| matches!(e, Event::LineLost { .. })));
    }
    assert!(s.log[k0].has(|e| matches!(e, Event::GraceStarted { .. })));
    let lost_ev = s.log[l]
        .events
        .iter()
        .find(|e| matches!(e, Event::LineLost { .. }))
        .unwrap()
        .clone();
    let Event::LineLost { t_s, pose } = lost_ev else {
        unreachable!()
    };
    assert!((t_s - stamp(l).as_secs()).abs() < 1e-9);
    assert_eq!(pose, s.pose);
    assert_eq!(s.d.recovery_start(), Some(stamp(l)));
    assert_eq!(s.d.mode(stamp(l + 1)), TrackerMode::Recovery);
    // The paper profile pushes the VO pose at loss (Algorithm "recovery", line 3).
    assert!(s.p().recovery.push_pose_on_loss);
    assert_eq!(s.map.len(), crumbs_before + 1);
    assert_eq!(s.map.last(), Some(&s.pose));
}

#[test]
fn tuned_does_not_push_the_loss_pose() {
    let mut s = Script::load("tuned");
    s.follow_then_lose(0.0);
    assert!(s.map.is_empty());
}

// =====================================================================================
// Stage 1: spin direction, candidate slowing, confirmation, timeout
// =====================================================================================

#[test]
fn stage1_spins_toward_the_side_the_line_was_last_seen() {
    for (e, clockwise) in [(0.3, true), (-0.3, false)] {
        let mut s = Script::load("paper");
        let l = s.follow_then_lose(e);
        assert!(s.log[l].has(|ev| matches!(
            ev,
            Event::Stage1Started { clockwise: c, .. } if *c == clockwise
        )));
        let frac = s.p().recovery.spin_fraction;
        // Counter-clockwise (left) is the right wheel forward.
        let want = if clockwise { -frac } else { frac };
        for t in s.run(10, lost()) {
            assert_eq!(t.behaviour(), Behaviour::Spin);
            assert!((spin_rate(t.command()) - want).abs() < 1e-12, "{t:?}");
        }
    }
}

#[test]
fn the_start_search_turns_at_its_own_rate_and_slows_for_a_candidate() {
    let mut p = profile("tuned");
    p.recovery.acquire_heading_limit_deg = 100.0;
    p.recovery.acquire_spin_fraction = 0.2;
    let mut s = Script::new(p);
    let t = s.tick(lost());
    assert_eq!(t.behaviour(), Behaviour::Acquire);
    assert!((spin_rate(t.command()).abs() - 0.2).abs() < 1e-12, "{t:?}");
    let t = s.tick(candidate());
    assert_eq!(t.behaviour(), Behaviour::Acquire);
    let rate = spin_rate(t.command()).abs();
    assert!(
        rate <= s.p().recovery.candidate_spin_fraction + 1e-12,
        "{t:?}"
    );
}

/// `acquire_sweep_step_deg`: with no line in view the start search swings out from the
/// start heading one step further at each reversal, left first, and never past
/// `acquire_heading_limit_deg`.
#[test]
fn the_start_search_swings_wider_at_each_reversal() {
    let mut p = profile("tuned");
    p.recovery.acquire_heading_limit_deg = 100.0;
    p.recovery.acquire_sweep_step_deg = 15.0;
    let mut s = Script::new(p);
    // The robot turns 1 deg a tick the way it is told.
    let mut turns = Vec::new();
    let mut last = 0.0f64;
    for _ in 0..2000 {
        let t = s.tick(lost());
        assert_eq!(t.behaviour(), Behaviour::Acquire);
        let dir = spin_rate(t.command()).signum();
        if last != 0.0 && dir != last {
            turns.push(s.pose.theta.to_degrees().round());
        }
        last = dir;
        s.pose = Pose2::new(0.0, 0.0, s.pose.theta + dir * 1f64.to_radians());
    }
    let want = [15.0, -30.0, 45.0, -60.0, 75.0, -90.0, 100.0, -100.0, 100.0];
    assert!(turns.len() >= want.len(), "{turns:?}");
    for (got, want) in turns.iter().zip(want) {
        assert!((got - want).abs() <= 1.5, "{turns:?}");
    }
}

#[test]
fn a_candidate_slows_the_spin() {
    let mut s = Script::load("paper");
    s.follow_then_lose(-0.2);
    let r = s.p().recovery.clone();
    assert!(r.hold_on_candidate && r.candidate_spin_fraction < r.spin_fraction);
    let t = s.tick(lost());
    assert!((spin_rate(t.command()) - r.spin_fraction).abs() < 1e-12);
    let t = s.tick(candidate());
    assert_eq!(t.behaviour(), Behaviour::Spin);
    assert!((spin_rate(t.command()) - r.candidate_spin_fraction).abs() < 1e-12);
    // A visible blob too small to be a candidate does not slow the spin.
    let t = s.tick(seen());
    assert!((spin_rate(t.command()) - r.spin_fraction).abs() < 1e-12);
}

#[test]
fn n_confirm_consecutive_frames_reacquire_and_the_robot_holds_while_confirming() {
    let mut s = Script::load("paper");
    let n = s.p().recovery.n_confirm as usize;
    assert!(n >= 2);
    s.follow_then_lose(0.1);
    s.run(5, lost());
    let c0 = s.next;
    for t in s.run(n - 1, confirming()) {
        assert_eq!(t.behaviour(), Behaviour::Confirming, "{t:?}");
        assert_eq!(t.command(), WheelCommand::STOP);
        assert!(t.events.is_empty());
    }
    let t = s.tick(confirming());
    assert_eq!(t.k, c0 + n - 1);
    assert!(t.has(|e| matches!(
        e,
        Event::Reacquired {
            cycle: 0,
            stage: 1,
            ..
        }
    )));
    assert_eq!(t.behaviour(), Behaviour::Stabilize);
    assert_eq!(t.command(), WheelCommand::STOP);
}

#[test]
fn a_failing_frame_resets_the_confirmation_count() {
    let mut s = Script::load("paper");
    let n = s.p().recovery.n_confirm as usize;
    s.follow_then_lose(0.1);
    // n - 1 confirming, one visible but failing frame, n - 1 confirming: no reacquisition.
    for failing in [seen(), candidate(), lost(), far(0.0)] {
        s.run(n - 1, confirming());
        let t = s.tick(failing);
        assert_eq!(t.behaviour(), Behaviour::Spin, "the spin resumes: {t:?}");
    }
    s.run(n - 1, confirming());
    assert_eq!(s.count(|e| matches!(e, Event::Reacquired { .. })), 0);
    // The n-th consecutive one confirms.
    let t = s.tick(confirming());
    assert!(t.has(|e| matches!(e, Event::Reacquired { .. })));
}

#[test]
fn stage1_times_out_after_spin_max_of_spinning() {
    let mut s = Script::load("paper");
    let l = s.follow_then_lose(0.1);
    let t1 = ticks(s.p().recovery.spin_max_s);
    let t = s.run_until(lost(), t1 + 1, |e| matches!(e, Event::Stage1Timeout { .. }));
    assert_eq!(t.k, l + t1);
    assert!(t.has(|e| matches!(e, Event::Stage1Timeout { cycle: 0, .. })));
    for t in &s.log[l..l + t1] {
        assert_eq!(t.behaviour(), Behaviour::Spin);
    }
    // Without a crumb farther than 0.10 m (the loss pose is where the robot stands),
    // Stage 2 is skipped and Stage 1 starts again with the next cycle.
    assert!(t.has(|e| matches!(e, Event::Stage2NoTarget { cycle: 0, .. })));
    assert!(t.has(|e| matches!(e, Event::Stage1Started { cycle: 1, .. })));
}

#[test]
fn ticks_spent_holding_for_a_confirmation_do_not_count_against_t_spin() {
    let mut s = Script::load("paper");
    let n = s.p().recovery.n_confirm as usize;
    let l = s.follow_then_lose(0.1);
    let t1 = ticks(s.p().recovery.spin_max_s);
    s.run(10, lost());
    // Two broken confirmations: n - 1 holding ticks each (the breaking frame spins).
    s.run(n - 1, confirming());
    s.run(5, candidate());
    s.run(n - 1, confirming());
    let held = 2 * (n - 1);
    let t = s.run_until(lost(), t1 + held + 1, |e| {
        matches!(e, Event::Stage1Timeout { .. })
    });
    assert_eq!(t.k, l + t1 + held);
}

#[test]
fn tuned_sweeps_round_the_lines_heading_before_the_full_spin() {
    let mut s = Script::load("tuned");
    let r = s.p().recovery.clone();
    assert!(r.sweep_deg > 0.0 && r.sweep_s > 0.0, "tuned sweeps");
    let l = s.follow_then_lose(0.0);
    // The heading follows the in-place turn the commands ask for (0.5 m/s wheels, 0.12
    // m apart), starting with Stage 1's first command.
    let turn = |c: WheelCommand| 0.5 * (c.right - c.left) / 0.12 * DT;
    s.pose.theta = wrap_angle(s.pose.theta + turn(s.log[l].command()));
    let (sweep, spin) = (ticks(r.sweep_s), ticks(r.spin_max_s));
    let step = turn(WheelCommand::new(-r.spin_fraction, r.spin_fraction));
    let mut reversals = 0;
    let mut last = spin_rate(s.log[l].command()).signum();
    for k in 0..sweep + spin {
        let t = s.tick(lost());
        if t.has(|e| matches!(e, Event::Stage1Timeout { .. })) {
            assert_eq!(t.k, l + 1 + k);
            assert_eq!(k + 1, sweep + spin, "T_spin counts only after the sweep");
            return;
        }
        let dir = spin_rate(t.command()).signum();
        if k < sweep {
            // Within the sweep angle, give or take the step that crosses it.
            assert!(
                s.pose.theta.abs() <= r.sweep_deg.to_radians() + step + 1e-9,
                "tick {k}: heading {} deg",
                s.pose.theta.to_degrees()
            );
            reversals += (dir != last) as usize;
        }
        last = dir;
        s.pose.theta = wrap_angle(s.pose.theta + turn(t.command()));
    }
    panic!("no Stage 1 timeout after the sweep and T_spin ({reversals} reversals)");
}

// =====================================================================================
// Stage 2 and the cycle budget
// =====================================================================================

/// Crumbs around the origin: one within the 0.10 m minimum, three beyond it.
fn crumbs() -> Vec<Pose2> {
    vec![
        Pose2::new(0.08, 0.0, 0.0),
        Pose2::new(0.6, 0.1, 0.0),
        Pose2::new(-0.25, 0.05, 0.0),
        Pose2::new(1.0, -1.0, 0.0),
    ]
}

fn with_crumbs(name: &str) -> Script {
    crumbed(Script::load(name))
}

/// `s` with `crumbs()` in its breadcrumb map.
fn crumbed(mut s: Script) -> Script {
    for c in crumbs() {
        s.map.push(c);
    }
    s
}

#[test]
fn stage1_timeout_starts_stage2_toward_the_nearest_crumb_beyond_the_minimum() {
    let mut s = with_crumbs("paper");
    let l = s.follow_then_lose(0.1);
    let t1 = ticks(s.p().recovery.spin_max_s);
    let min_m = s.p().recovery.crumb_min_distance_m;
    let want = expected_target(&crumbs(), &s.pose, min_m);
    let t = s.run_until(lost(), t1 + 1, |e| matches!(e, Event::Stage1Timeout { .. }));
    assert_eq!(t.k, l + t1);
    let started = t
        .events
        .iter()
        .find_map(|e| match e {
            Event::Stage2Started {
                cycle,
                target,
                distance_m,
                ..
            } => Some((*cycle, *target, *distance_m)),
            _ => None,
        })
        .expect("Stage2Started on the timeout tick");
    assert_eq!(started.0, 0);
    assert_eq!(started.1, want);
    assert!((started.2 - want.distance_to(&s.pose)).abs() < 1e-12);
    assert_eq!(t.behaviour(), Behaviour::Navigate);
    // The target is behind-left of the robot (facing +x): angle first, a left turn.
    let c = t.command();
    assert!(c.right > 0.0 && c.left < 0.0, "{c:?}");
}

#[test]
fn stage2_arrives_when_the_vo_pose_reaches_the_crumb() {
    let mut s = with_crumbs("paper");
    s.follow_then_lose(0.1);
    let t1 = ticks(s.p().recovery.spin_max_s);
    let arrive = s.p().recovery.arrive_m;
    let target = expected_target(&crumbs(), &s.pose, s.p().recovery.crumb_min_distance_m);
    s.run_until(lost(), t1 + 1, |e| matches!(e, Event::Stage2Started { .. }));
    // Turned toward the crumb and half-way there: still navigating, driving forward.
    let bearing = (target.y - s.pose.y).atan2(target.x - s.pose.x);
    s.pose = Pose2::new(target.x / 2.0, target.y / 2.0, bearing);
    for t in s.run(5, lost()) {
        assert_eq!(t.behaviour(), Behaviour::Navigate);
        assert!(t.command().left > 0.0 && t.command().right > 0.0);
        assert!(t.events.is_empty());
    }
    // Within arrive_m: arrived, and (paper: no alignment) Stage 1 again, next cycle.
    s.pose = Pose2::new(target.x + 0.5 * arrive, target.y, bearing);
    let t = s.tick(lost());
    assert!(t.has(|e| matches!(e, Event::Stage2Arrived { cycle: 0, .. })));
    assert!(t.has(|e| matches!(e, Event::Stage1Started { cycle: 1, .. })));
    assert_eq!(t.behaviour(), Behaviour::Spin);
}

#[test]
fn stage2_times_out_after_t_step() {
    let mut s = with_crumbs("paper");
    s.follow_then_lose(0.1);
    let t1 = ticks(s.p().recovery.spin_max_s);
    let t2 = ticks(s.p().recovery.step_timeout_s);
    let st = s.run_until(lost(), t1 + 1, |e| matches!(e, Event::Stage2Started { .. }));
    // The robot never gets there (its pose does not change).
    let t = s.run_until(lost(), t2 + 1, |e| matches!(e, Event::Stage2Timeout { .. }));
    assert_eq!(t.k, st.k + t2);
    assert!(t.has(|e| matches!(e, Event::Stage2Timeout { cycle: 0, .. })));
    assert!(t.has(|e| matches!(e, Event::Stage1Started { cycle: 1, .. })));
    for t in &s.log[st.k..t.k] {
        assert_eq!(t.behaviour(), Behaviour::Navigate);
    }
}

#[test]
fn the_paper_ignores_confirmations_while_navigating_and_tuned_counts_them() {
    // paper: drive on, no reacquisition before arrival.
    let mut s = with_crumbs("paper");
    s.follow_then_lose(0.1);
    let t1 = ticks(s.p().recovery.spin_max_s);
    s.run_until(lost(), t1 + 1, |e| matches!(e, Event::Stage2Started { .. }));
    let n = s.p().recovery.n_confirm as usize;
    for t in s.run(3 * n, confirming()) {
        assert_eq!(t.behaviour(), Behaviour::Navigate);
        assert!(t.events.is_empty());
    }
    // tuned: hold while confirming, then reacquire in Stage 2.
    let mut s = with_crumbs("tuned");
    s.follow_then_lose(0.1);
    let t1 = first_stage1_ticks(s.p());
    s.run_until(lost(), t1 + 1, |e| matches!(e, Event::Stage2Started { .. }));
    for t in s.run(n - 1, confirming()) {
        assert_eq!(t.behaviour(), Behaviour::Confirming);
        assert_eq!(t.command(), WheelCommand::STOP);
    }
    let t = s.tick(confirming());
    assert!(t.has(|e| matches!(
        e,
        Event::Reacquired {
            cycle: 0,
            stage: 2,
            ..
        }
    )));
}

#[test]
fn tuned_turns_to_the_crumb_heading_on_arrival() {
    let mut s = with_crumbs("tuned");
    s.follow_then_lose(0.1);
    let t1 = first_stage1_ticks(s.p());
    s.run_until(lost(), t1 + 1, |e| matches!(e, Event::Stage2Started { .. }));
    let target = expected_target(&crumbs(), &s.pose, s.p().recovery.crumb_min_distance_m);
    // Arrive facing 90 deg off the crumb's heading.
    s.pose = Pose2::new(target.x, target.y, target.theta + PI / 2.0);
    let t = s.tick(lost());
    assert!(t.has(|e| matches!(e, Event::Stage2Arrived { .. })));
    assert_eq!(t.behaviour(), Behaviour::AlignCrumb);
    // Turning right toward the heading.
    let t = s.tick(lost());
    assert_eq!(t.behaviour(), Behaviour::AlignCrumb);
    assert!(spin_rate(t.command()) < 0.0);
    // Facing it: Stage 1 of the next cycle.
    s.pose.theta = target.theta;
    let t = s.tick(lost());
    assert!(t.has(|e| matches!(e, Event::Stage1Started { cycle: 1, .. })));
}

#[test]
fn after_a_crumb_before_a_corner_tuned_accepts_the_outgoing_segment_on_the_corners_side() {
    for side in [Side::Left, Side::Right] {
        let mut s = with_crumbs("tuned");
        let r = s.p().recovery.clone();
        approach_corner(&mut s, side);
        let t1 = first_stage1_ticks(s.p());
        let long =
            ticks(s.p().line_following.corner_advance_s + s.p().line_following.corner_pivot_s)
                + ticks(r.grace_s)
                + t1
                + 2;
        s.run_until(lost(), long, |e| matches!(e, Event::Stage2Started { .. }));
        let target = expected_target(&crumbs(), &s.pose, r.crumb_min_distance_m);
        s.pose = Pose2::new(target.x, target.y, target.theta);
        let t = s.tick(lost());
        assert!(t.has(|e| matches!(e, Event::Stage2Arrived { .. })), "{t:?}");
        s.run_until(lost(), 3, |e| {
            matches!(e, Event::Stage1Started { cycle: 1, .. })
        });
        // 100 deg round from the crumb's heading: beyond the straight limit, within the
        // corner's. Away from the corner's side it is refused ...
        let turn = 100f64.to_radians();
        let sign = if side == Side::Left { 1.0 } else { -1.0 };
        let n = r.n_confirm as usize;
        s.pose.theta = wrap_angle(target.theta - sign * turn);
        for t in s.run(2 * n, confirming()) {
            assert!(
                !t.has(|e| matches!(e, Event::Reacquired { .. })),
                "{side:?} {t:?}"
            );
        }
        // ... toward it, the outgoing segment, it is the line.
        s.pose.theta = wrap_angle(target.theta + sign * turn);
        let t = s.run_until(confirming(), n, |e| matches!(e, Event::Reacquired { .. }));
        assert!(t.has(|e| matches!(e, Event::Reacquired { .. })), "{side:?}");
    }
}

#[test]
fn n_max_failed_cycles_exhaust_the_budget_and_stop_for_good() {
    let mut s = with_crumbs("paper");
    let r = s.p().recovery.clone();
    let (t1, t2, n_max) = (
        ticks(r.spin_max_s),
        ticks(r.step_timeout_s),
        r.n_max as usize,
    );
    let l = s.follow_then_lose(0.1);
    let expected = l + n_max * t1 + (n_max - 1) * t2;
    let t = s.run_until(lost(), expected - l + 1, |e| {
        matches!(e, Event::RecoveryFailed { .. })
    });
    assert_eq!(t.k, expected);
    assert!(t.has(|e| matches!(
        e,
        Event::RecoveryFailed {
            reason: FailReason::BudgetExhausted,
            ..
        }
    )));
    assert_eq!(t.behaviour(), Behaviour::Failed);
    assert_eq!(t.command(), WheelCommand::STOP);
    assert_eq!(s.count(|e| matches!(e, Event::Stage1Timeout { .. })), n_max);
    assert_eq!(
        s.count(|e| matches!(e, Event::Stage2Started { .. })),
        n_max - 1
    );
    assert_eq!(
        s.count(|e| matches!(e, Event::Stage2Timeout { .. })),
        n_max - 1
    );
    for c in 0..n_max as u32 {
        assert_eq!(
            s.count(|e| matches!(e, Event::Stage1Started { cycle, .. } if *cycle == c)),
            1,
            "cycle {c}"
        );
    }
    assert_phase_failed_forever(&mut s);
}

#[test]
fn without_crumbs_stage2_is_skipped_and_the_budget_still_ends_the_search() {
    let mut s = Script::load("paper");
    let r = s.p().recovery.clone();
    let (t1, n_max) = (ticks(r.spin_max_s), r.n_max as usize);
    let l = s.follow_then_lose(0.1);
    let t = s.run_until(lost(), n_max * t1 + 1, |e| {
        matches!(e, Event::RecoveryFailed { .. })
    });
    assert_eq!(t.k, l + n_max * t1);
    assert_eq!(
        s.count(|e| matches!(e, Event::Stage2NoTarget { .. })),
        n_max - 1
    );
    assert_eq!(s.count(|e| matches!(e, Event::Stage2Started { .. })), 0);
    assert_phase_failed_forever(&mut s);
}

/// After a failure: STOP for good, whatever the cues, and no more events.
fn assert_phase_failed_forever(s: &mut Script) {
    assert_eq!(s.d.phase(), Phase::Failed);
    let cues = [confirming(), line(0.5), lost(), candidate(), far(0.1)];
    for i in 0..200 {
        s.threat = if i % 3 == 0 { Some(0.3) } else { None };
        s.pose = Pose2::new(0.01 * i as f64, 0.0, 0.0);
        let t = s.tick(cues[i % cues.len()]);
        assert_eq!(t.behaviour(), Behaviour::Failed, "{t:?}");
        assert_eq!(t.command(), WheelCommand::STOP);
        assert!(t.events.is_empty(), "{t:?}");
    }
    assert_eq!(s.d.phase(), Phase::Failed);
}

// =====================================================================================
// Stabilisation
// =====================================================================================

/// Loses the line and reacquires it in Stage 1; the tick of `Reacquired`.
fn reacquire(s: &mut Script) -> usize {
    s.follow_then_lose(0.1);
    s.run(5, lost());
    let n = s.p().recovery.n_confirm as usize;
    let t = s.run_until(confirming(), n, |e| matches!(e, Event::Reacquired { .. }));
    t.k
}

#[test]
fn reacquisition_holds_still_then_recovers_with_relaxed_thresholds() {
    let mut s = Script::load("paper");
    let r = s.p().recovery.clone();
    let (hold, relax) = (ticks(r.stabilize_s), ticks(r.post_relax_s));
    assert!(hold > 0 && relax > 0);
    let rk = reacquire(&mut s);
    for t in s.run(hold - 1, line(0.1)) {
        assert_eq!(t.behaviour(), Behaviour::Stabilize, "{t:?}");
        assert_eq!(t.command(), WheelCommand::STOP);
        assert!(t.events.is_empty());
        assert_eq!(s.d.mode(stamp(t.k + 1)), TrackerMode::Recovery);
    }
    let t = s.tick(line(0.1));
    assert_eq!(t.k, rk + hold);
    assert!(t.has(|e| matches!(e, Event::Recovered { .. })));
    assert_eq!(t.behaviour(), Behaviour::Follow);
    assert_ne!(t.command(), WheelCommand::STOP);
    assert_eq!(s.d.phase(), Phase::Following);
    assert_eq!(s.d.recovery_start(), None);
    // PostRecoveryRelaxed for post_relax_s from the Recovered tick, then Normal.
    let rec = t.k;
    for k in rec..rec + relax {
        assert_eq!(
            s.d.mode(stamp(k)),
            TrackerMode::PostRecoveryRelaxed,
            "k {k}"
        );
    }
    assert_eq!(s.d.mode(stamp(rec + relax)), TrackerMode::Normal);
    for t in s.run(relax + 5, line(0.0)) {
        assert_eq!(t.behaviour(), Behaviour::Follow);
        assert!(t.events.is_empty());
    }
    assert_eq!(s.d.mode(stamp(s.next)), TrackerMode::Normal);
    // A new loss goes through the grace window again.
    s.follow_then_lose(0.1);
}

#[test]
fn the_hold_ignores_the_line_until_it_ends() {
    // A line that flickers during the hold does not end it early.
    let mut s = Script::load("paper");
    let hold = ticks(s.p().recovery.stabilize_s);
    let rk = reacquire(&mut s);
    for i in 0..hold - 1 {
        let t = s.tick(if i % 2 == 0 { lost() } else { line(0.3) });
        assert_eq!(t.behaviour(), Behaviour::Stabilize);
        assert!(t.events.is_empty());
    }
    let t = s.tick(line(0.0));
    assert_eq!(t.k, rk + hold);
    assert!(t.has(|e| matches!(e, Event::Recovered { .. })));
}

#[test]
fn a_line_gone_at_the_end_of_the_hold_is_stabilize_lost_and_the_search_goes_on() {
    let mut s = Script::load("paper");
    let hold = ticks(s.p().recovery.stabilize_s);
    let rk = reacquire(&mut s);
    s.run(hold - 1, line(0.0));
    let t = s.tick(lost());
    assert_eq!(t.k, rk + hold);
    assert!(t.has(|e| matches!(e, Event::StabilizeLost { .. })));
    assert!(!t.has(|e| matches!(e, Event::Recovered { .. })));
    // The search continues with a later cycle (the implementation counts the failed
    // hold as an attempt; see the report).
    assert!(t.has(|e| matches!(e, Event::Stage1Started { cycle, .. } if *cycle >= 1)));
    assert_eq!(t.behaviour(), Behaviour::Spin);
    assert_ne!(s.d.phase(), Phase::Following);
    assert_eq!(s.d.mode(stamp(s.next)), TrackerMode::Recovery);
}

/// Algorithm "recovery": when Stabilize fails, the procedure falls through to the
/// budget check and then NavigateToNearest (Stage 2); `after_failed_attempt`'s doc
/// says it handles "a stabilisation that lost the line". `stabilize()` instead starts
/// Stage 1 directly, so a failed hold never navigates to a breadcrumb.
#[test]

fn a_failed_hold_with_crumbs_goes_to_stage2_as_in_the_algorithm() {
    let mut s = with_crumbs("paper");
    let hold = ticks(s.p().recovery.stabilize_s);
    reacquire(&mut s);
    s.run(hold - 1, line(0.0));
    let t = s.tick(lost());
    assert!(t.has(|e| matches!(e, Event::StabilizeLost { .. })));
    assert!(
        t.has(|e| matches!(e, Event::Stage2Started { .. })),
        "events {:?}",
        t.events
    );
}

// =====================================================================================
// P1 over P2 and P3
// =====================================================================================

#[test]
fn a_threat_within_d_warn_overrides_following() {
    let mut s = Script::load("paper");
    let (a, lf) = (s.p().avoidance.clone(), s.p().line_following.clone());
    s.run(20, line(0.0));
    // Just beyond d_warn: nothing.
    s.threat = Some(a.d_warn_m + 0.01);
    let t = s.tick(line(0.0));
    assert_eq!(t.behaviour(), Behaviour::Follow);
    assert!(t.events.is_empty());
    // At d_warn: warn, slowed, steering toward the wider gap.
    s.threat = Some(a.d_warn_m);
    s.gap = Some(Side::Left);
    let t = s.tick(line(0.0));
    assert_eq!(t.behaviour(), Behaviour::AvoidWarn);
    assert!(t.has(|e| matches!(e, Event::AvoidStarted { pivot: false, .. })));
    let c = t.command();
    assert!(((c.left + c.right) / 2.0 - lf.v_base * a.warn_speed_scale).abs() < 1e-12);
    assert!(c.right > c.left, "toward the left gap: {c:?}");
    assert!(s.d.following(), "breadcrumbs go on while P1 only slows");
    s.gap = Some(Side::Right);
    let c = s.tick(line(0.0)).command();
    assert!(c.left > c.right, "toward the right gap: {c:?}");
}

#[test]
fn with_warn_hold_a_warn_without_the_line_holds_the_followed_course_slowed() {
    let mut p = profile("paper");
    p.avoidance.warn_hold_without_line = true;
    let mut s = Script::new(p);
    let a = s.p().avoidance.clone();
    // Following a gentle right curve, then the line goes out of view.
    s.run(20, line(0.2));
    let followed = s.tick(line(0.2)).command();
    assert!(followed.left > followed.right, "{followed:?}");
    s.threat = Some(a.d_warn_m - 0.1);
    s.gap = Some(Side::Left);
    let t = s.tick(lost());
    assert_eq!(t.behaviour(), Behaviour::AvoidWarn);
    let k = a.warn_speed_scale;
    let expect = WheelCommand::new(k * followed.left, k * followed.right);
    assert_eq!(t.command(), expect, "not toward the left gap");
    // For the grace window from the last frame with the line; then the line is not
    // just out of view, and the paper's steer toward the gap takes over.
    let g = ticks(s.p().recovery.grace_s);
    for t in s.run(g - 1, lost()) {
        assert_eq!(t.command(), expect, "{t:?}");
    }
    let c = s.tick(lost()).command();
    assert!(
        c.right > c.left,
        "after the grace window, toward the left gap: {c:?}"
    );
    // With the line in view, the paper's steer toward the gap as before.
    let c = s.tick(line(0.0)).command();
    assert!(c.right > c.left, "{c:?}");
    // Within d_near, the pivot.
    s.threat = Some(a.d_near_m - 0.1);
    assert_eq!(s.tick(lost()).behaviour(), Behaviour::AvoidPivot);
}

#[test]
fn a_threat_overrides_recovery_and_freezes_the_spin_timer() {
    let mut s = Script::load("paper");
    let a = s.p().avoidance.clone();
    let (t1, rel) = (ticks(s.p().recovery.spin_max_s), ticks(a.release_s));
    let l = s.follow_then_lose(0.1);
    s.run(10, lost());
    s.threat = Some((a.d_near_m + a.d_warn_m) / 2.0);
    let threat_ticks = 15;
    for (i, t) in s.run(threat_ticks, lost()).into_iter().enumerate() {
        assert_eq!(t.behaviour(), Behaviour::AvoidWarn, "{t:?}");
        assert_eq!(
            t.has(|e| matches!(e, Event::AvoidStarted { .. })),
            i == 0,
            "{t:?}"
        );
    }
    // Clear: avoidance lasts release_s more, then Stage 1 resumes where it was.
    s.threat = None;
    for t in s.run(rel, lost()) {
        assert_eq!(t.behaviour(), Behaviour::AvoidWarn);
    }
    let t = s.tick(lost());
    assert!(t.has(|e| matches!(e, Event::AvoidEnded { .. })));
    assert_eq!(t.behaviour(), Behaviour::Spin);
    let timeout = s.run_until(lost(), t1, |e| matches!(e, Event::Stage1Timeout { .. }));
    assert_eq!(timeout.k, l + t1 + threat_ticks + rel);
    // Nothing but avoidance events happened while avoiding.
    let avoiding = &s.log[l + 11..l + 11 + threat_ticks + rel];
    assert!(avoiding.iter().all(|t| t
        .events
        .iter()
        .all(|e| matches!(e, Event::AvoidStarted { .. }))));
}

#[test]
fn recovery_waits_for_avoidance_to_end() {
    // The line goes while an obstacle is in the way: no recovery until P1 lets go,
    // then loss is declared at once (the grace window ran during the avoidance).
    let mut s = Script::load("paper");
    let a = s.p().avoidance.clone();
    let g = ticks(s.p().recovery.grace_s);
    let rel = ticks(a.release_s);
    s.run(20, line(0.0));
    s.threat = Some(a.d_warn_m - 0.1);
    for t in s.run(g + 10, lost()) {
        assert_eq!(t.behaviour(), Behaviour::AvoidWarn);
        assert!(!t.has(|e| matches!(e, Event::LineLost { .. })));
    }
    s.threat = None;
    s.run(rel, lost());
    let t = s.tick(lost());
    assert!(t.has(|e| matches!(e, Event::AvoidEnded { .. })));
    assert!(t.has(|e| matches!(e, Event::LineLost { .. })));
    assert_eq!(t.behaviour(), Behaviour::Spin);
}

#[test]
fn a_near_threat_pivots_for_at_most_pivot_max() {
    let mut s = Script::load("paper");
    let a = s.p().avoidance.clone();
    s.run(20, line(0.0));
    s.threat = Some(a.d_near_m - 0.25);
    s.gap = Some(Side::Right);
    let a0 = s.next;
    let t = s.tick(line(0.0));
    assert_eq!(t.behaviour(), Behaviour::AvoidPivot);
    assert!(t.has(|e| matches!(e, Event::AvoidStarted { pivot: true, .. })));
    assert!(!s.d.following(), "no breadcrumbs while pivoting");
    // Pivot in place toward the right gap.
    assert!((spin_rate(t.command()) + a.pivot_turn).abs() < 1e-12);
    // The obstacle stays: the pivot is cut at the hard timeout.
    let max = ticks(a.pivot_max_s);
    s.run(max + 5, line(0.0));
    let run = &s.log[a0..];
    assert_eq!(longest_run(run, Behaviour::AvoidPivot), max);
    assert_eq!(run[max].behaviour(), Behaviour::AvoidWarn);
    // No new pivot during the cooldown.
    let cool = ticks(a.pivot_cooldown_s);
    s.run(cool, line(0.0));
    for t in &s.log[a0 + max..a0 + max + cool] {
        assert_eq!(t.behaviour(), Behaviour::AvoidWarn, "{t:?}");
    }
}

/// `hold_side` and `pivot_keeps_side`: the side chosen at the pivot's start holds
/// while the gaps turn round with the pivot; without them (the paper's reading) the
/// pivot follows the larger gap of every frame, back and forth.
#[test]
fn with_hold_side_the_pivot_keeps_the_side_it_started_toward() {
    for (hold_side, keeps) in [(false, false), (true, false), (false, true)] {
        let mut p = profile("paper");
        p.avoidance.hold_side = hold_side;
        p.avoidance.pivot_keeps_side = keeps;
        let mut s = Script::new(p);
        let a = s.p().avoidance.clone();
        s.run(20, line(0.0));
        s.threat = Some(a.d_near_m - 0.25);
        let mut rates = Vec::new();
        for k in 0..ticks(a.pivot_min_s) {
            s.gap = Some(if (k / 3) % 2 == 0 {
                Side::Right
            } else {
                Side::Left
            });
            let t = s.tick(line(0.0));
            assert_eq!(t.behaviour(), Behaviour::AvoidPivot, "{t:?}");
            rates.push(spin_rate(t.command()).signum());
        }
        let flips = rates.windows(2).filter(|w| w[0] != w[1]).count();
        if hold_side || keeps {
            assert_eq!(flips, 0, "{rates:?}");
            assert!(rates[0] < 0.0, "toward the right gap first");
        } else {
            assert!(flips >= 5, "{rates:?}");
        }
        // The pivot ends in the warn zone; the next one, with the larger gap on the
        // left, turns left unless the side is held for the whole avoidance.
        s.threat = Some((a.d_near_m + a.d_warn_m) / 2.0);
        assert_eq!(s.tick(line(0.0)).behaviour(), Behaviour::AvoidWarn);
        s.threat = Some(a.d_near_m - 0.25);
        s.gap = Some(Side::Left);
        let t = s.tick(line(0.0));
        assert_eq!(t.behaviour(), Behaviour::AvoidPivot, "{t:?}");
        let left = spin_rate(t.command()) > 0.0;
        assert_eq!(left, !hold_side, "{t:?}");
    }
}

#[test]
fn a_pivot_ends_at_pivot_min_once_the_threat_is_no_longer_near() {
    let mut s = Script::load("paper");
    let a = s.p().avoidance.clone();
    s.run(20, line(0.0));
    s.threat = Some(a.d_near_m - 0.1);
    let a0 = s.next;
    s.tick(line(0.0));
    // Now in the warn zone: the pivot is held exactly pivot_min_s, then warn.
    s.threat = Some((a.d_near_m + a.d_warn_m) / 2.0);
    let min = ticks(a.pivot_min_s);
    s.run(min + 5, line(0.0));
    let run = &s.log[a0..];
    assert_eq!(longest_run(run, Behaviour::AvoidPivot), min);
    assert_eq!(run[min].behaviour(), Behaviour::AvoidWarn);
}

/// Paper, P1: "If d <= d_near, it carries out an immediate bounded pivot (hold
/// 1.0-3.0 s)". When the obstacle leaves the view at once (the usual case: the pivot
/// turns the camera away from it) the release check (clearance above resume for
/// release_s, 0.3 s) ends the avoidance before the pivot's minimum hold.
#[test]

fn a_pivot_is_held_for_pivot_min_even_if_the_obstacle_leaves_the_view() {
    let mut s = Script::load("paper");
    let a = s.p().avoidance.clone();
    s.run(20, line(0.0));
    s.threat = Some(a.d_near_m - 0.1);
    let a0 = s.next;
    s.tick(line(0.0));
    s.threat = None;
    let min = ticks(a.pivot_min_s);
    s.run(min + ticks(a.release_s) + 5, line(0.0));
    let run = &s.log[a0..];
    assert!(
        longest_run(run, Behaviour::AvoidPivot) >= min,
        "pivot held {} ticks, pivot_min_s is {min} ticks; behaviours {:?}",
        longest_run(run, Behaviour::AvoidPivot),
        run.iter().map(|t| t.behaviour()).collect::<Vec<_>>()
    );
    assert_eq!(
        s.first(a0, |e| matches!(e, Event::AvoidEnded { .. }))
            .map(|k| k >= a0 + min),
        Some(true)
    );
}

#[test]
fn avoidance_ends_only_after_the_clearance_stays_above_resume_for_release_s() {
    let mut s = Script::load("paper");
    let a = s.p().avoidance.clone();
    let rel = ticks(a.release_s);
    assert!(rel >= 2);
    s.run(20, line(0.0));
    s.threat = Some((a.d_near_m + a.d_warn_m) / 2.0);
    s.run(5, line(0.0));
    // Between d_warn and the resume clearance: still avoiding (hysteresis).
    s.threat = Some((a.d_warn_m + a.resume_clearance_m) / 2.0);
    for t in s.run(3 * rel, line(0.0)) {
        assert_eq!(t.behaviour(), Behaviour::AvoidWarn);
    }
    // Clear for release_s - one tick, then a one-frame flicker: the clock restarts.
    s.threat = Some(a.resume_clearance_m + 0.2);
    s.run(rel, line(0.0));
    s.threat = Some(a.d_warn_m - 0.05);
    s.tick(line(0.0));
    assert_eq!(s.count(|e| matches!(e, Event::AvoidEnded { .. })), 0);
    // Clear (no obstacle at all) from tick c: AvoidEnded at c + ticks(release_s).
    s.threat = None;
    let c = s.next;
    let t = s.run_until(line(0.1), rel + 1, |e| {
        matches!(e, Event::AvoidEnded { .. })
    });
    assert_eq!(t.k, c + rel);
    assert_eq!(t.behaviour(), Behaviour::Follow);
    for t in &s.log[c..c + rel] {
        assert_eq!(t.behaviour(), Behaviour::AvoidWarn);
    }
    assert!(s.d.following());
}

// =====================================================================================
// naive and tuned
// =====================================================================================

#[test]
fn naive_spins_until_the_line_shows_with_no_stage2_and_no_budget() {
    let mut s = with_crumbs("naive");
    let r = s.p().recovery.clone();
    assert_eq!(r.n_confirm, 1);
    let l = s.follow_then_lose(0.3);
    assert!(s.log[l].has(|e| matches!(
        e,
        Event::Stage1Started {
            clockwise: true,
            ..
        }
    )));
    // Ten times T_spin with the crumbs at hand: just the spin, at the full rate (no
    // slowing for candidates).
    let n = 10 * ticks(r.spin_max_s);
    let cues = [lost(), candidate(), lost(), far(0.2)];
    for i in 0..n {
        let t = s.tick(cues[i % cues.len()]);
        assert_eq!(t.behaviour(), Behaviour::Spin, "{t:?}");
        assert!((spin_rate(t.command()) + r.spin_fraction).abs() < 1e-12);
        assert!(t.events.is_empty(), "{t:?}");
    }
    // The first frame that shows the line reacquires it.
    let t = s.tick(confirming());
    assert!(t.has(|e| matches!(e, Event::Reacquired { cycle: 0, .. })));
    let t = s.run_until(line(0.0), ticks(r.stabilize_s).max(1), |e| {
        matches!(e, Event::Recovered { .. })
    });
    assert_eq!(t.behaviour(), Behaviour::Follow);
    assert_eq!(s.count(|e| matches!(e, Event::Stage2Started { .. })), 0);
    assert_eq!(s.count(|e| matches!(e, Event::Stage1Timeout { .. })), 0);
    assert_eq!(s.map.len(), crumbs().len(), "naive pushes no loss pose");
}

/// naive.toml: "no budget (the episode's 30 s timeout ends a hopeless search)". A line
/// that shows for one frame and is gone the next ends the (zero-length) hold with
/// StabilizeLost, and `stabilize()` counts that against n_max whatever the strategy:
/// after n_max such flickers the naive baseline reports RecoveryFailed.
#[test]

fn naive_has_no_budget_even_when_the_line_flickers() {
    let mut s = Script::load("naive");
    s.follow_then_lose(0.3);
    let n_max = s.p().recovery.n_max as usize;
    for _ in 0..2 * n_max {
        s.tick(confirming());
        s.run(3, lost());
    }
    assert_eq!(
        s.count(|e| matches!(e, Event::RecoveryFailed { .. })),
        0,
        "events: {:?}",
        s.log
            .iter()
            .flat_map(|t| t.events.clone())
            .collect::<Vec<_>>()
    );
    assert_ne!(s.d.phase(), Phase::Failed);
}

#[test]
fn tuned_refuses_confirmations_facing_back_along_the_line() {
    let heading = 0.3;
    let mut s = Script::load("tuned");
    let r = s.p().recovery.clone();
    assert!(r.reject_reversed);
    let n = r.n_confirm as usize;
    s.pose = Pose2::new(0.0, 0.0, heading);
    s.follow_then_lose(0.1);
    // Turned 180 deg: confirming frames count for nothing, and the spin does not even
    // slow for them.
    s.pose.theta = wrap_angle(heading + PI);
    for t in s.run(3 * n, confirming()) {
        assert_eq!(t.behaviour(), Behaviour::Spin, "{t:?}");
        assert!((spin_rate(t.command()).abs() - r.spin_fraction).abs() < 1e-12);
        assert!(t.events.is_empty());
    }
    // Just past the reversal limit: still refused.
    s.pose.theta = wrap_angle(heading - (r.reversal_limit_deg + 2.0).to_radians());
    for t in s.run(3 * n, confirming()) {
        assert_eq!(t.behaviour(), Behaviour::Spin, "{t:?}");
    }
    // Within the limit of the line's direction (no corner was seen): accepted.
    s.pose.theta = wrap_angle(heading + (r.reacquire_heading_limit_deg - 2.0).to_radians());
    let t = s.run_until(confirming(), n, |e| matches!(e, Event::Reacquired { .. }));
    assert!(t.has(|e| matches!(e, Event::Reacquired { stage: 1, .. })));

    // The paper profile takes the reversed confirmation.
    let mut s = Script::load("paper");
    assert!(!s.p().recovery.reject_reversed);
    s.pose = Pose2::new(0.0, 0.0, heading);
    s.follow_then_lose(0.1);
    s.pose.theta = wrap_angle(heading + PI);
    let c0 = s.next;
    let t = s.run_until(confirming(), n, |e| matches!(e, Event::Reacquired { .. }));
    assert_eq!(t.k, c0 + n - 1);
}

// =====================================================================================
// Corners: the line seen to run into a corner, then out of view
// =====================================================================================

/// The near blob of a corner ahead whose outgoing segment leaves the image on `side`.
fn corner(e: f64, side: Side) -> LineCue {
    LineCue {
        exit: Some(side),
        ..line(e)
    }
}

/// Follows a straight line, then a corner toward `side`, then loses the line; the tick
/// of the first absent frame.
fn approach_corner(s: &mut Script, side: Side) -> usize {
    s.run(20, line(0.0));
    s.run(10, corner(0.05, side));
    s.next
}

#[test]
fn a_corner_drives_on_then_pivots_toward_its_side_before_any_grace_window() {
    for side in [Side::Left, Side::Right] {
        let mut s = Script::load("paper");
        let k0 = approach_corner(&mut s, side);
        let lf = s.p().line_following.clone();
        let advance = ticks(lf.corner_advance_s);
        let window = ticks(lf.corner_advance_s + lf.corner_pivot_s);
        let grace = ticks(lf.corner_advance_s + lf.corner_pivot_s + s.p().recovery.grace_s);
        let ts = s.run(grace, lost());
        for t in &ts {
            assert!(!t.has(|e| matches!(e, Event::LineLost { .. })), "{t:?}");
            let i = t.k - k0;
            let c = t.command();
            if i < advance {
                // Straight on to the corner, at the corner speed.
                assert_eq!(t.behaviour(), Behaviour::Corner, "{t:?}");
                let v = lf.v_base * lf.corner_speed_scale;
                assert!((c.left - v).abs() < 1e-12 && (c.right - v).abs() < 1e-12);
            } else {
                let want = if i < window {
                    Behaviour::Corner
                } else {
                    Behaviour::Grace
                };
                assert_eq!(t.behaviour(), want, "{t:?}");
                // Counter-clockwise (left) is the right wheel forward.
                let rate = spin_rate(c);
                let expect = match side {
                    Side::Left => lf.corner_turn,
                    Side::Right => -lf.corner_turn,
                };
                assert!((rate - expect).abs() < 1e-12, "{t:?}");
            }
        }
        // Only now is the line lost, and Stage 1 spins on toward the corner's side.
        let t = s.tick(lost());
        assert!(t.has(|e| matches!(e, Event::LineLost { .. })));
        assert!(t.has(|e| matches!(
            e,
            Event::Stage1Started { clockwise, .. } if *clockwise == (side == Side::Right)
        )));
    }
}

#[test]
fn the_outgoing_segment_found_during_the_corner_pivot_is_followed_without_a_loss() {
    let mut s = Script::load("paper");
    let k0 = approach_corner(&mut s, Side::Left);
    let lf = s.p().line_following.clone();
    s.run(ticks(lf.corner_advance_s) + 3, lost());
    let t = s.tick(line(-0.6));
    assert_eq!(t.behaviour(), Behaviour::Follow);
    // e < 0: the line is left, the PD turns left.
    assert!(t.command().right > t.command().left);
    assert_eq!(s.first(k0, |e| matches!(e, Event::LineLost { .. })), None);
}

#[test]
fn a_line_that_ran_on_into_the_far_field_keeps_the_last_command_in_the_grace_window() {
    // A corner seen, then the line continues (no exit): a later dropout is no corner.
    let mut s = Script::load("paper");
    s.run(10, corner(0.1, Side::Left));
    let last = s.run(10, line(0.0)).last().unwrap().command();
    let t = s.tick(lost());
    assert_eq!(t.behaviour(), Behaviour::Grace);
    assert_eq!(t.command(), last);
}

#[test]
fn a_corner_ahead_slows_the_robot_by_the_corner_speed_scale() {
    let mut p = profile("paper");
    p.line_following.corner_speed_scale = 0.5;
    let mut s = Script::new(p);
    let straight = s.tick(line(0.0)).command();
    let t = s.tick(corner(0.0, Side::Left));
    assert!(
        (t.command().left - 0.5 * straight.left).abs() < 1e-12,
        "{t:?}"
    );
}

// =====================================================================================
// Reacquisition must face the course's direction of travel (tuned)
// =====================================================================================

/// A tuned script that follows the line heading 0 and loses it (after a corner toward
/// `corner_side`, if any); Stage 1 running.
fn tuned_lost(corner_side: Option<Side>) -> Script {
    let mut s = Script::load("tuned");
    s.run(20, line(0.0));
    if let Some(side) = corner_side {
        s.run(5, corner(0.0, side));
    }
    s.run_until(lost(), 200, |e| matches!(e, Event::LineLost { .. }));
    s
}

/// Confirms at `heading_deg` for N_confirm frames; true if reacquired.
fn confirms_at(s: &mut Script, heading_deg: f64) -> bool {
    s.pose = Pose2::new(0.0, 0.0, heading_deg.to_radians());
    let n = s.p().recovery.n_confirm as usize;
    s.run(n, confirming())
        .iter()
        .any(|t| t.has(|e| matches!(e, Event::Reacquired { .. })))
}

#[test]
fn tuned_refuses_a_confirmation_facing_away_from_the_course_direction() {
    let limit = profile("tuned").recovery.reacquire_heading_limit_deg;
    assert!(limit <= 60.0, "ground truth refuses more than 60 deg");
    // Without a corner: within the limit either way, nothing beyond it.
    for (h, ok) in [(0.0, true), (limit - 5.0, true), (-(limit - 5.0), true)] {
        let mut s = tuned_lost(None);
        assert_eq!(confirms_at(&mut s, h), ok, "heading {h}");
    }
    for h in [limit + 10.0, -(limit + 10.0), 113.0, 180.0] {
        let mut s = tuned_lost(None);
        assert!(!confirms_at(&mut s, h), "heading {h}");
        // Still searching.
        assert!(
            matches!(s.d.phase(), Phase::Stage1 { .. }),
            "{:?}",
            s.d.phase()
        );
    }
}

#[test]
fn after_a_corner_tuned_accepts_the_outgoing_branch_on_the_corner_side_only() {
    let p = profile("tuned").recovery;
    let turn = 125.0;
    assert!(turn < p.reversal_limit_deg);
    let mut s = tuned_lost(Some(Side::Left));
    assert!(confirms_at(&mut s, turn));
    let mut s = tuned_lost(Some(Side::Left));
    assert!(!confirms_at(&mut s, -turn));
    let mut s = tuned_lost(Some(Side::Right));
    assert!(confirms_at(&mut s, -turn));
    let mut s = tuned_lost(Some(Side::Right));
    assert!(!confirms_at(&mut s, 180.0));
}

/// A corner just ahead (`confirming_corner`), failing the alignment test.
fn corner_ahead() -> LineCue {
    LineCue {
        confirming: false,
        confirming_corner: true,
        incoming_in_view: true,
        ..corner(0.0, Side::Left)
    }
}

/// Shows `cue` at `heading_deg` for N_confirm frames; true if reacquired.
fn reacquires_with(s: &mut Script, heading_deg: f64, cue: LineCue) -> bool {
    s.pose = Pose2::new(0.0, 0.0, heading_deg.to_radians());
    let n = s.p().recovery.n_confirm as usize;
    s.run(n, cue)
        .iter()
        .any(|t| t.has(|e| matches!(e, Event::Reacquired { .. })))
}

#[test]
fn a_corner_ahead_confirms_only_facing_the_way_the_line_was_followed() {
    let p = profile("tuned").recovery;
    let limit = p.reacquire_heading_limit_deg;
    for side in [None, Some(Side::Left)] {
        for (h, ok) in [(0.0, true), (limit - 5.0, true), (-(limit - 5.0), true)] {
            let mut s = tuned_lost(side);
            assert_eq!(
                reacquires_with(&mut s, h, corner_ahead()),
                ok,
                "{side:?} {h}"
            );
        }
        // Beyond the straight limit, even toward a corner seen before the loss, where
        // an aligned confirmation is accepted up to `reversal_limit_deg`.
        for h in [limit + 10.0, 125.0, -125.0, 180.0] {
            let mut s = tuned_lost(side);
            assert!(!reacquires_with(&mut s, h, corner_ahead()), "{side:?} {h}");
        }
    }
    assert!(125.0 < p.reversal_limit_deg);
    let mut s = tuned_lost(Some(Side::Left));
    assert!(confirms_at(&mut s, 125.0));
    // With no heading ever followed, nothing vouches for the corner's incoming arm.
    let mut s = tuned_lost_at_the_start();
    assert!(!reacquires_with(&mut s, 0.0, corner_ahead()));
}

/// `tuned` without the start search, lost at its start: the line was never followed.
fn tuned_lost_at_the_start() -> Script {
    let mut p = profile("tuned");
    p.recovery.acquire_heading_limit_deg = 0.0;
    let mut s = Script::new(p);
    s.run_until(lost(), 200, |e| matches!(e, Event::LineLost { .. }));
    s
}

#[test]
fn without_a_line_ever_followed_tuned_has_no_direction_to_hold_a_confirmation_to() {
    // A start where the camera cannot see the line (just short of a sharp apex).
    let mut s = tuned_lost_at_the_start();
    assert!(confirms_at(&mut s, 127.0));
}

#[test]
fn after_a_stage2_arrival_the_crumb_heading_is_the_direction_to_face() {
    // The line was followed heading 0; the crumb behind lies on a bend, heading 1 rad.
    let crumb = Pose2::new(-0.3, 0.0, 1.0);
    let limit = profile("tuned").recovery.reacquire_heading_limit_deg;
    let at_crumb = |s: &mut Script| {
        s.map.push(crumb);
        s.run(20, line(0.0));
        s.run_until(lost(), 400, |e| matches!(e, Event::Stage2Started { .. }));
        s.pose = Pose2::new(crumb.x, crumb.y, 0.0);
        s.run_until(lost(), 400, |e| {
            matches!(e, Event::Stage1Started { cycle: 1, .. })
        });
    };
    let h = crumb.theta.to_degrees();
    // Within the limit of the crumb's heading (beyond it from the loss heading): taken.
    let mut s = Script::load("tuned");
    at_crumb(&mut s);
    assert!(h + 0.5 * limit > limit);
    assert!(confirms_at(&mut s, h + 0.5 * limit));
    // The loss heading, beyond the limit from the crumb's: refused.
    let mut s = Script::load("tuned");
    at_crumb(&mut s);
    assert!(h > limit);
    assert!(!confirms_at(&mut s, 0.0));
}

/// Nothing of the line in view but a far blob beyond where the followed line ended
/// (`LineCue::beyond`, refused by the far-field gate): a worn stretch.
fn beyond(e: f64) -> LineCue {
    LineCue {
        beyond: Some(e),
        ..lost()
    }
}

/// `forward_search_m`: a loss off a followed stretch where a line was seen beyond it
/// drives on along the last arc and confirms as Stage 1 does (Reacquired at stage 0).
/// The line beyond is steered for over the whole distance; with nothing in view the
/// search ends after `forward_unseen_m`. Distances are measured from its own
/// commands. Ended without the line, Stage 1 searches there at once (no sweep: it
/// times out after T_spin exactly). A visual loss, with nothing seen beyond, spins at
/// once as the paper's recovery does.
#[test]
fn the_forward_search_drives_on_then_searches_where_it_ended() {
    let mut p = profile("tuned");
    p.recovery.forward_search_m = 0.5;
    p.recovery.forward_unseen_m = 0.3;
    let (v_base, scale) = (p.line_following.v_base, p.recovery.forward_speed_scale);
    let speed_mps = p.robot.wheel_speed_mps * v_base * scale;
    let g = ticks(p.recovery.grace_s);
    let n_confirm = p.recovery.n_confirm as usize;
    let spin_max = ticks(p.recovery.spin_max_s);
    let mut s = crumbed(Script::new(p.clone()));
    s.run(20, line(0.0));
    let t = s.run_until(lost(), g + 1, |e| matches!(e, Event::LineLost { .. }));
    assert!(t.has(|e| matches!(e, Event::Stage1Started { cycle: 0, .. })));
    assert!(!t.has(|e| matches!(e, Event::ForwardStarted { .. })));
    for (cue, returns, distance_m) in [
        (lost(), true, 0.0),
        (beyond(0.2), false, 0.5),
        (lost(), false, 0.3),
    ] {
        let mut s = crumbed(Script::new(p.clone()));
        s.run(20, line(0.0));
        let t = s.run_until(beyond(0.0), g + 1, |e| matches!(e, Event::LineLost { .. }));
        assert!(t.has(
            |e| matches!(e, Event::ForwardStarted { curvature, .. } if curvature.abs() < 1e-9)
        ));
        assert!(!t.has(|e| matches!(e, Event::Stage1Started { .. })));
        assert_eq!(t.behaviour(), Behaviour::Forward);
        let c = t.command();
        assert!(
            (c.left - v_base * scale).abs() < 1e-12 && c.left == c.right,
            "{c:?}"
        );
        let lost_at = t.k;
        if returns {
            s.run(4, lost());
            let t = s.run_until(confirming(), n_confirm, |e| {
                matches!(
                    e,
                    Event::Reacquired {
                        stage: 0,
                        cycle: 0,
                        ..
                    }
                )
            });
            assert_eq!(t.k, lost_at + 4 + n_confirm);
            continue;
        }
        let max = (distance_m / (speed_mps * DT)).ceil() as usize + 2;
        let t = s.run_until(cue, max, |e| matches!(e, Event::ForwardEnded { .. }));
        // The distance at the forward speed, the first tick (no command yet) not counted.
        let want = lost_at + (distance_m / (speed_mps * DT) - 1e-9).ceil() as usize;
        assert_eq!(t.k, want);
        assert!(t.has(|e| matches!(e, Event::Stage1Started { cycle: 0, .. })));
        assert!(!t.has(|e| matches!(e, Event::Stage2Started { .. })));
        assert_eq!(t.behaviour(), Behaviour::Spin);
        let driving = &s.log[lost_at..t.k];
        assert!(driving.iter().all(|t| t.behaviour() == Behaviour::Forward));
        if cue.beyond.is_some() {
            // Toward the line beyond, right of centre: the left wheel leads.
            let c = driving.last().unwrap().command();
            assert!(c.left > c.right && c.right > 0.0, "{c:?}");
        }
        let t = s.run_until(lost(), spin_max + 1, |e| {
            matches!(e, Event::Stage1Timeout { .. })
        });
        assert_eq!(t.k, want + spin_max);
    }
}

/// The forward search holds its arc's heading against the odometry: turned off it (a
/// P1 pivot on the way), with nothing in view, it steers back toward the heading the
/// line ran at, the more the farther off, within the arc's bound; on it, straight on.
#[test]
fn the_forward_search_steers_back_onto_the_heading_the_line_ran_at() {
    let p = profile("tuned");
    let g = ticks(p.recovery.grace_s);
    let command_at = |theta_deg: f64| {
        let mut s = crumbed(Script::new(p.clone()));
        s.run(20, line(0.0));
        let t = s.run_until(beyond(0.0), g + 1, |e| matches!(e, Event::LineLost { .. }));
        assert!(t.has(|e| matches!(e, Event::ForwardStarted { .. })));
        s.pose = Pose2::new(0.1, 0.0, theta_deg.to_radians());
        let t = s.tick(lost());
        assert_eq!(t.behaviour(), Behaviour::Forward);
        p.robot.curvature(&t.command())
    };
    assert!(command_at(0.0).abs() < 1e-9);
    let (left_10, left_40) = (command_at(10.0), command_at(40.0));
    // Turned left of the heading: back to the right, harder the farther off.
    assert!(left_10 < 0.0 && left_40 < left_10, "{left_10} {left_40}");
    assert!(left_40 >= -2.0 - 1e-9, "{left_40}");
    let right_10 = command_at(-10.0);
    assert!((right_10 + left_10).abs() < 1e-9, "{right_10} {left_10}");
}

/// After a forward search that ended without the line, the course turned within the
/// worn stretch by a side not seen: the spin there confirms facing up to
/// `forward_turn_limit_deg` off the followed heading, either way, and refuses the
/// line already driven, behind.
#[test]
fn after_the_forward_search_the_spin_confirms_a_turn_either_way_but_not_the_way_back() {
    let mut p = profile("tuned");
    p.recovery.forward_search_m = 0.3;
    let limit = p.recovery.forward_turn_limit_deg.to_radians();
    let straight = p.recovery.reacquire_heading_limit_deg.to_radians();
    assert!(straight < 0.8 * limit);
    let n = p.recovery.n_confirm as usize;
    for (heading, confirms) in [
        (0.9 * limit, true),
        (-0.9 * limit, true),
        (PI - 0.5 * (PI - limit), false),
        (-PI + 0.5 * (PI - limit), false),
    ] {
        let mut s = crumbed(Script::new(p.clone()));
        s.run(20, line(0.0));
        let g = ticks(p.recovery.grace_s) + 1;
        s.run_until(beyond(0.0), g, |e| matches!(e, Event::LineLost { .. }));
        s.run_until(lost(), 200, |e| matches!(e, Event::ForwardEnded { .. }));
        s.pose = Pose2::new(0.0, 0.0, heading);
        let got = s
            .run(n + 1, confirming())
            .iter()
            .any(|t| t.has(|e| matches!(e, Event::Reacquired { stage: 1, .. })));
        assert_eq!(got, confirms, "heading {:.0} deg", heading.to_degrees());
    }
    // Without a forward search, the same turn off a straight is refused.
    let mut s = Script::load("tuned");
    s.follow_then_lose(0.0);
    s.pose = Pose2::new(0.0, 0.0, 0.9 * limit);
    let refused = s
        .run(n + 1, confirming())
        .iter()
        .all(|t| !t.has(|e| matches!(e, Event::Reacquired { .. })));
    assert!(refused);
}

/// A line that lies on the breadcrumbs, faced against the way they were driven
/// (`against_course`), is not confirmed in Stage 1 with `reject_reversed`; the same
/// line faced the course's way is. `paper` takes it either way.
#[test]
fn a_line_faced_against_the_way_the_crumbs_were_driven_is_not_confirmed() {
    let against = LineCue {
        against_course: true,
        ..confirming()
    };
    for (profile, refused) in [("tuned", true), ("paper", false)] {
        for cue in [against, confirming()] {
            let mut s = Script::load(profile);
            s.follow_then_lose(0.0);
            let n = s.p().recovery.n_confirm as usize;
            let got = s
                .run(n + 1, cue)
                .iter()
                .any(|t| t.has(|e| matches!(e, Event::Reacquired { .. })));
            let want = !(refused && cue.against_course);
            assert_eq!(got, want, "{profile}: {cue:?}");
        }
    }
}

/// In the forward search itself the robot has driven on past where the line ran out:
/// it confirms a line turned either way up to `forward_turn_limit_deg`, as the
/// search's Stage 1 does (a hidden sharp corner's outgoing arm, steered onto). A
/// corner ahead counts only with its incoming arm in view: driven on past a hidden
/// corner, the outgoing arm crosses the view from the bottom row to one side.
#[test]
fn the_forward_search_confirms_a_turn_either_way_and_a_corner_only_with_its_incoming_arm() {
    let p = profile("tuned");
    let limit = p.recovery.forward_turn_limit_deg.to_radians();
    let straight = p.recovery.reacquire_heading_limit_deg.to_radians();
    assert!(straight < 0.8 * limit);
    let n = p.recovery.n_confirm as usize;
    let no_arm = LineCue {
        incoming_in_view: false,
        ends_in_view: false,
        ..corner_ahead()
    };
    for (heading, cue, confirms) in [
        (0.9 * limit, confirming(), true),
        (-0.9 * limit, confirming(), true),
        (PI, confirming(), false),
        (0.0, corner_ahead(), true),
        (0.0, no_arm, false),
    ] {
        let mut s = crumbed(Script::new(p.clone()));
        s.run(20, line(0.0));
        let g = ticks(p.recovery.grace_s) + 1;
        let t = s.run_until(beyond(0.0), g, |e| matches!(e, Event::LineLost { .. }));
        assert!(t.has(|e| matches!(e, Event::ForwardStarted { .. })));
        s.pose = Pose2::new(0.0, 0.0, heading);
        let log = s.run(n + 1, cue);
        let got = log
            .iter()
            .any(|t| t.has(|e| matches!(e, Event::Reacquired { stage: 0, .. })));
        assert_eq!(
            got,
            confirms,
            "heading {:.0} deg, {cue:?}",
            heading.to_degrees()
        );
        assert!(log
            .iter()
            .all(|t| !t.has(|e| matches!(e, Event::ForwardEnded { .. }))));
    }
}

#[test]
fn after_a_stage2_arrival_a_corner_ahead_confirms_without_its_incoming_arm_in_view() {
    // Beside a sharp corner the incoming arm can run past the camera's nearest floor,
    // the other arm alone in view; at a crumb the robot stands on the line driven.
    let no_arm = LineCue {
        incoming_in_view: false,
        ends_in_view: false,
        ..corner_ahead()
    };
    let mut s = Script::load("tuned");
    let crumb = Pose2::new(-0.3, 0.0, 0.0);
    s.map.push(crumb);
    s.follow_then_lose(0.0);
    assert!(!reacquires_with(&mut s, 0.0, no_arm));
    s.run_until(lost(), 400, |e| matches!(e, Event::Stage2Started { .. }));
    s.pose = crumb;
    s.run_until(lost(), 400, |e| {
        matches!(e, Event::Stage1Started { cycle: 1, .. })
    });
    assert!(reacquires_with(&mut s, 0.0, no_arm));
}

// ---- issue 16: kidnap detection and the approach

#[test]
fn after_a_kidnap_the_stale_heading_no_longer_refuses_the_line() {
    let mut s = Script::load("tuned");
    assert!(s.p().recovery.reject_reversed);
    s.follow_then_lose(0.0);
    // The odometry says the robot faces back along the line it followed: refused.
    s.pose = Pose2::new(0.0, 0.0, PI);
    let n = s.p().recovery.n_confirm as usize;
    for t in s.run(n + 2, confirming()) {
        assert!(!t.has(|e| matches!(e, Event::Reacquired { .. })), "{t:?}");
    }
    // A kidnap was detected: that heading means nothing any more.
    let mut events = Vec::new();
    s.d.pose_unknown(stamp(s.next), &mut events);
    let t = s.run_until(confirming(), n + 1, |e| {
        matches!(e, Event::Reacquired { .. })
    });
    assert!(t.k < s.next);
}

#[test]
fn a_line_too_far_to_confirm_is_approached_then_confirmed() {
    let mut p = profile("tuned");
    p.recovery.approach_max_m = 1.0;
    let mut s = Script::new(p);
    s.follow_then_lose(0.0);
    // Seen on the floor 0.6 m ahead and 0.3 m to the left: drive there, turning left.
    let near = LineCue {
        approach: Some([0.6, 0.3]),
        ..candidate()
    };
    let t = s.tick(near);
    assert_eq!(t.behaviour(), Behaviour::Approach, "{t:?}");
    assert!(t.command().right > t.command().left, "{t:?}");
    // Only the far field shows it, right of centre: steer right toward it, forward.
    let t = s.tick(far(0.3));
    assert_eq!(t.behaviour(), Behaviour::Approach, "{t:?}");
    assert!(
        t.command().left > t.command().right && t.command().left > 0.0,
        "{t:?}"
    );
    // Beside it, the confirmation as in any Stage 1.
    let n = s.p().recovery.n_confirm as usize;
    s.run_until(confirming(), n + 1, |e| {
        matches!(e, Event::Reacquired { stage: 1, .. })
    });
    // Off (the built-in profiles): the same cue only slows the spin.
    let mut s = Script::load("tuned");
    s.follow_then_lose(0.0);
    assert_eq!(s.tick(near).behaviour(), Behaviour::Spin);
}

#[test]
fn a_kidnap_with_the_map_kept_waits_for_the_pose_before_stage2_and_the_heading() {
    let mut s = with_crumbs("paper");
    s.follow_then_lose(0.1);
    let mut events = Vec::new();
    // Kidnapped at heading 0 (the map's frame): the crumbs stay, but in another frame
    // than the pose; Stage 1's timeout finds no Stage 2 target.
    s.d.pose_unknown_in_map(0.0, stamp(s.next), &mut events);
    assert!(s.d.map_unusable());
    let t1 = ticks(s.p().recovery.spin_max_s);
    let t = s.run_until(lost(), t1 + 2, |e| matches!(e, Event::Stage1Timeout { .. }));
    assert!(
        t.has(|e| matches!(e, Event::Stage2NoTarget { .. })),
        "{t:?}"
    );
    // Found again: the crumbs serve, and the next timeout starts Stage 2.
    s.d.pose_found();
    assert!(!s.d.map_unusable());
    let t = s.run_until(lost(), t1 + 2, |e| matches!(e, Event::Stage1Timeout { .. }));
    assert!(t.has(|e| matches!(e, Event::Stage2Started { .. })), "{t:?}");
}

#[test]
fn the_heading_at_a_kidnap_refuses_the_way_back_once_the_pose_is_found() {
    let mut s = Script::load("tuned");
    s.follow_then_lose(0.0);
    let mut events = Vec::new();
    s.d.pose_unknown_in_map(0.0, stamp(s.next), &mut events);
    s.d.pose_found();
    // Relocalised facing back along the line (pi from the heading at the kidnap).
    s.pose = Pose2::new(0.0, 0.0, PI);
    let n = s.p().recovery.n_confirm as usize;
    for t in s.run(n + 2, confirming()) {
        assert!(!t.has(|e| matches!(e, Event::Reacquired { .. })), "{t:?}");
    }
    // Facing the line's way: confirmed.
    s.pose = Pose2::new(0.0, 0.0, 0.05);
    s.run_until(confirming(), n + 1, |e| {
        matches!(e, Event::Reacquired { .. })
    });
}

#[test]
fn a_second_kidnap_before_the_first_is_found_keeps_the_map_lost() {
    let mut s = with_crumbs("paper");
    s.follow_then_lose(0.1);
    let mut events = Vec::new();
    s.d.pose_unknown_in_map(0.0, stamp(s.next), &mut events);
    // Kidnapped again before any relocalisation: still lost, not followed in between.
    s.d.pose_unknown_in_map(1.0, stamp(s.next), &mut events);
    assert!(s.d.map_unusable());
    s.d.pose_found();
    assert!(!s.d.map_unusable());
    // Given up instead: usable again, as a new map.
    s.d.pose_unknown_in_map(0.0, stamp(s.next), &mut events);
    s.d.map_given_up();
    assert!(!s.d.map_unusable());
}

/// A line that comes back in the grace window with the robot turned past the reversal
/// test's limits (a pivot onto the stretch already driven) is not taken up: the grace
/// window runs on. Facing the way the line ran, it is followed again.
#[test]
fn a_line_returning_in_the_grace_window_facing_back_is_not_followed() {
    let mut s = Script::load("tuned");
    let straight = s.p().recovery.reacquire_heading_limit_deg.to_radians();
    s.run(20, line(0.0));
    let t = s.tick(lost());
    assert!(t.has(|e| matches!(e, Event::GraceStarted { .. })), "{t:?}");
    s.pose = Pose2::new(0.0, 0.0, PI - 0.2);
    for t in s.run(3, line(0.0)) {
        assert!(!t.has(|e| matches!(e, Event::GraceEnded { .. })), "{t:?}");
        assert_ne!(t.behaviour(), Behaviour::Follow, "{t:?}");
    }
    s.pose = Pose2::new(0.0, 0.0, 0.5 * straight);
    let t = s.tick(line(0.0));
    assert!(t.has(|e| matches!(e, Event::GraceEnded { .. })), "{t:?}");
    assert_eq!(t.behaviour(), Behaviour::Follow);
    // The paper's profile has no reversal test: it follows whatever comes back.
    let mut s = Script::load("paper");
    s.run(20, line(0.0));
    s.tick(lost());
    s.pose = Pose2::new(0.0, 0.0, PI - 0.2);
    assert_eq!(s.tick(line(0.0)).behaviour(), Behaviour::Follow);
}

/// `forward_search_m` at a loss that looked like a corner (the end of a line before a
/// worn stretch on a curve looks like one) with a line seen beyond it before the loss,
/// turned toward the corner's exit (straight on, it does not count: see
/// `a_line_beyond_a_corner_counts_only_when_seen_toward_its_exit`): Stage 1 searches at
/// the end first; when it finds nothing, the robot turns back to the heading where the
/// line ran out and searches forward from there (its Stage 1 stays in the same cycle)
/// before any Stage 2. In a visual loss (nothing beyond until the line returns in
/// Stage 1), Stage 2 follows as in the paper's recovery.
#[test]
fn after_a_corners_empty_stage1_the_forward_search_runs_from_where_the_line_ran_out() {
    let mut p = profile("tuned");
    p.recovery.forward_search_m = 0.3;
    let spin_max = ticks(p.recovery.spin_max_s);
    let mut s = crumbed(Script::new(p.clone()));
    approach_corner(&mut s, Side::Left);
    s.run_until(lost(), 400, |e| matches!(e, Event::LineLost { .. }));
    s.tick(beyond(0.3));
    let t = s.run_until(lost(), spin_max + 1, |e| {
        matches!(e, Event::Stage1Timeout { .. })
    });
    assert!(t.has(|e| matches!(e, Event::Stage2Started { .. })), "{t:?}");
    let mut s = crumbed(Script::new(p));
    approach_corner(&mut s, Side::Left);
    s.tick(lost());
    s.pose = Pose2::new(0.0, 0.0, 0.5);
    let t = s.run_until(beyond(0.3), 400, |e| matches!(e, Event::LineLost { .. }));
    assert!(t.has(|e| matches!(e, Event::Stage1Started { cycle: 0, .. })));
    assert!(!t.has(|e| matches!(e, Event::ForwardStarted { .. })));
    // The corner's pivot turned the robot; Stage 1 ends without the line.
    s.pose = Pose2::new(0.0, 0.0, 1.2);
    let t = s.run_until(lost(), spin_max + 1, |e| {
        matches!(e, Event::Stage1Timeout { .. })
    });
    assert!(
        !t.has(|e| matches!(e, Event::Stage2Started { .. })),
        "{t:?}"
    );
    // Turning back to the heading the line ran at (0): to the right.
    assert_eq!(t.behaviour(), Behaviour::Forward);
    assert!(t.command().left > t.command().right, "{t:?}");
    s.pose = Pose2::IDENTITY;
    let t = s.run_until(lost(), 2, |e| matches!(e, Event::ForwardStarted { .. }));
    assert_eq!(t.behaviour(), Behaviour::Forward);
    let t = s.run_until(lost(), 200, |e| matches!(e, Event::ForwardEnded { .. }));
    assert!(
        t.has(|e| matches!(e, Event::Stage1Started { cycle: 0, .. })),
        "{t:?}"
    );
    // That Stage 1 ends without the line too: now Stage 2 drives back.
    let t = s.run_until(lost(), spin_max + 1, |e| {
        matches!(e, Event::Stage1Timeout { .. })
    });
    assert!(
        t.has(|e| matches!(e, Event::Stage2Started { cycle: 0, .. })),
        "{t:?}"
    );
}

/// Off a stretch where the line ran out in view (its near blob ended inside the near
/// field: a worn stretch) with nothing seen beyond, Stage 1 searches at the end first;
/// when it finds nothing, the forward search runs from where the line ran out, in the
/// same cycle, before any Stage 2. In a visual loss the line was in view up to the far
/// field when it went: Stage 2 follows the empty Stage 1 as in the paper's recovery.
#[test]
fn where_the_line_ran_out_in_view_an_empty_stage1_searches_forward_before_stage2() {
    let p = profile("tuned");
    let stage1_max = ticks(p.recovery.spin_max_s + p.recovery.sweep_s) + 2;
    for ends in [true, false] {
        let mut s = crumbed(Script::new(p.clone()));
        let ending = LineCue {
            ends_in_view: ends,
            ..line(0.0)
        };
        s.run(20, ending);
        let t = s.run_until(lost(), 400, |e| matches!(e, Event::LineLost { .. }));
        assert!(t.has(|e| matches!(e, Event::Stage1Started { cycle: 0, .. })));
        let t = s.run_until(lost(), stage1_max, |e| {
            matches!(e, Event::Stage1Timeout { .. })
        });
        assert_eq!(
            t.has(|e| matches!(e, Event::Stage2Started { .. })),
            !ends,
            "ends {ends}: {t:?}"
        );
        if ends {
            // Turning back to where the line ran out (here already), then driving on.
            assert_eq!(t.behaviour(), Behaviour::Forward, "{t:?}");
            let t = s.run_until(lost(), 400, |e| matches!(e, Event::ForwardEnded { .. }));
            assert!(
                t.has(|e| matches!(e, Event::Stage1Started { cycle: 0, .. })),
                "{t:?}"
            );
        }
    }
}

/// `approach_after_forward`: in the Stage 1 where a forward search ended, a line in
/// view too far to confirm is driven to; a Stage 1 that no forward search preceded
/// spins past it (`approach_max_m` is 0).
#[test]
fn in_the_stage1_after_a_forward_search_a_line_too_far_to_confirm_is_approached() {
    let p = profile("tuned");
    assert!(p.recovery.approach_after_forward && p.recovery.approach_max_m == 0.0);
    let far_off = LineCue {
        approach: Some([0.4, 0.25]),
        ..candidate()
    };
    let mut s = crumbed(Script::new(p.clone()));
    s.run(20, line(0.0));
    let g = ticks(p.recovery.grace_s) + 1;
    s.run_until(beyond(0.0), g, |e| matches!(e, Event::LineLost { .. }));
    s.run_until(lost(), 400, |e| matches!(e, Event::ForwardEnded { .. }));
    let t = s.tick(far_off);
    assert_eq!(t.behaviour(), Behaviour::Approach, "{t:?}");
    // Toward the left: the right wheel leads.
    assert!(t.command().right > t.command().left, "{t:?}");
    let mut s = Script::load("tuned");
    s.follow_then_lose(0.0);
    let t = s.tick(far_off);
    assert_ne!(t.behaviour(), Behaviour::Approach, "{t:?}");
}

/// Follows a line whose near blob ends inside the near field (`ends`: a worn stretch
/// ahead) or runs on (a visual loss), then loses it until Stage 1 starts.
fn lose_where_the_line_ends(s: &mut Script, ends: bool) {
    s.run(
        20,
        LineCue {
            ends_in_view: ends,
            ..line(0.0)
        },
    );
    let t = s.run_until(lost(), 400, |e| matches!(e, Event::LineLost { .. }));
    assert!(t.has(|e| matches!(e, Event::Stage1Started { cycle: 0, .. })));
}

/// Where the line ran out in view (a worn stretch), the first Stage 1 already searches
/// as the one after a forward search does: a line too far to confirm is approached,
/// and a line turned further than a straight stretch's limit, up to
/// `forward_turn_limit_deg`, confirms (the course may turn inside the worn stretch).
/// After a visual loss (the whole line went at once) neither: the spin goes past the
/// far line, and the turned line is refused as reversed.
#[test]
fn where_the_line_ran_out_in_view_the_first_stage1_approaches_and_accepts_a_hidden_turn() {
    let p = profile("tuned");
    let r = &p.recovery;
    let turned = (r.reacquire_heading_limit_deg + r.forward_turn_limit_deg) / 2.0;
    assert!(turned > r.reacquire_heading_limit_deg && turned < r.forward_turn_limit_deg);
    let far_off = LineCue {
        approach: Some([0.4, 0.25]),
        ..candidate()
    };
    for ends in [true, false] {
        let mut s = crumbed(Script::new(p.clone()));
        lose_where_the_line_ends(&mut s, ends);
        let t = s.tick(far_off);
        assert_eq!(
            t.behaviour() == Behaviour::Approach,
            ends,
            "ends {ends}: {t:?}"
        );

        let mut s = crumbed(Script::new(p.clone()));
        lose_where_the_line_ends(&mut s, ends);
        s.pose = Pose2::new(0.0, 0.0, turned.to_radians());
        let n = r.n_confirm as usize;
        let ts = s.run(n + 1, confirming());
        assert_eq!(
            ts.iter()
                .any(|t| t.has(|e| matches!(e, Event::Reacquired { .. }))),
            ends,
            "ends {ends}, turned {turned} deg: {ts:?}"
        );
    }
}

/// Where the line is worn, the approach has the forward search's time, not T_spin: a
/// line a metre off takes longer than T_spin to reach at the approach's speed.
#[test]
fn where_the_line_ran_out_in_view_the_approach_outlasts_t_spin() {
    let p = profile("tuned");
    let mut s = crumbed(Script::new(p.clone()));
    lose_where_the_line_ends(&mut s, true);
    let far_off = LineCue {
        approach: Some([0.8, 0.1]),
        ..candidate()
    };
    let spin_max = ticks(p.recovery.spin_max_s);
    let approached = s
        .run(2 * spin_max, far_off)
        .iter()
        .filter(|t| t.behaviour() == Behaviour::Approach)
        .count();
    assert_eq!(approached, 2 * spin_max);
}

/// At a corner, a line seen beyond it is taken for the worn outgoing arm's
/// continuation (the first Stage 1 approaches a line too far to confirm) only when it
/// was seen with the robot turned toward the corner's exit: straight on along the
/// incoming arm the course turns away, and what shows ahead is another part of it.
#[test]
fn a_line_beyond_a_corner_counts_only_when_seen_toward_its_exit() {
    let p = profile("tuned");
    let far_off = LineCue {
        approach: Some([0.4, 0.25]),
        ..candidate()
    };
    for side in [Side::Left, Side::Right] {
        let sign = if side == Side::Left { 1.0 } else { -1.0 };
        for turned_deg in [0.0f64, 45.0] {
            let mut s = crumbed(Script::new(p.clone()));
            approach_corner(&mut s, side);
            s.tick(lost());
            s.pose.theta = sign * turned_deg.to_radians();
            s.tick(beyond(0.0));
            let t = s.run_until(lost(), 400, |e| matches!(e, Event::LineLost { .. }));
            assert!(t.has(|e| matches!(e, Event::Stage1Started { cycle: 0, .. })));
            let t = s.tick(far_off);
            assert_eq!(
                t.behaviour() == Behaviour::Approach,
                turned_deg > 0.0,
                "{side:?}, seen turned {turned_deg} deg toward the exit: {t:?}"
            );
        }
    }
}

/// After an approach, the spin beside the line turns the way the line runs on ahead
/// (`LineCue::runs_left`), whichever way Stage 1 spun before; the approach also ends
/// the sweep round the heading where the line ran out.
#[test]
fn after_an_approach_the_spin_turns_the_way_the_line_runs_on() {
    let p = profile("tuned");
    for left in [true, false] {
        let mut s = crumbed(Script::new(p.clone()));
        lose_where_the_line_ends(&mut s, true);
        let t = s.tick(LineCue {
            approach: Some([0.3, 0.0]),
            runs_left: Some(left),
            ..candidate()
        });
        assert_eq!(t.behaviour(), Behaviour::Approach, "{t:?}");
        // Beside it now: too near to approach, not yet aligned to confirm.
        for t in s.run(
            5,
            LineCue {
                runs_left: Some(left),
                ..candidate()
            },
        ) {
            assert_eq!(t.behaviour(), Behaviour::Spin, "{t:?}");
            let c = t.command();
            assert_eq!(c.right > c.left, left, "runs left {left}: {t:?}");
        }
    }
}
