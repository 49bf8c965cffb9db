//! `Simulation::run_paced` with a scripted clock: deadlines, misses and jitter are
//! checked against hand-computed schedules, with no timing of the machine involved.

use bracing::Error;
use bracing::sim::{Clock, Scenario, Simulation};
use std::time::Duration;

/// A clock whose time advances only by script: each `now()` call (the paced loop makes one at
/// the start and one after every step) adds `cost(call)`, and a sleep wakes `oversleep` after
/// its deadline.
struct Scripted<F: Fn(usize) -> Duration> {
    t: Duration,
    calls: usize,
    cost: F,
    oversleep: Duration,
}

impl<F: Fn(usize) -> Duration> Clock for Scripted<F> {
    fn now(&mut self) -> Duration {
        self.t += (self.cost)(self.calls);
        self.calls += 1;
        self.t
    }

    fn sleep_until(&mut self, deadline: Duration) -> Duration {
        self.t = self.t.max(deadline) + self.oversleep;
        self.t
    }
}

fn paper(duration: f64) -> Simulation {
    let mut sc = Scenario::paper();
    sc.simulation.duration = duration;
    sc.build().unwrap()
}

const MS: Duration = Duration::from_millis(1);
const US: Duration = Duration::from_micros(1);

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9
}

#[test]
fn steps_within_their_budget_miss_nothing_and_jitter_by_the_oversleep() {
    let mut sim = paper(0.1); // 20 steps of 5 ms
    let mut clock = Scripted {
        t: Duration::ZERO,
        calls: 0,
        cost: |call| if call == 0 { Duration::ZERO } else { MS },
        oversleep: 7 * US,
    };
    let r = sim.run_paced(1.0, &mut clock).unwrap();
    assert_eq!((r.steps, r.missed), (20, 0));
    assert!(close(r.jitter_max, 7e-6) && close(r.jitter_mean, 7e-6) && close(r.jitter_rms, 7e-6));
    // Step 1 finishes 1 ms after the start; every later one 1 ms after the previous wake.
    assert!(close(r.min_slack, 5e-3 - 1e-3 - 7e-6), "{}", r.min_slack);
    assert_eq!(r.max_lateness, 0.0);
    // The last wake is 20 · 5 ms + 7 µs after the start; the final now() adds 1 ms.
    assert!(close(r.wall_time, 0.1 + 7e-6 + 1e-3), "{}", r.wall_time);
}

#[test]
fn slow_steps_miss_until_the_schedule_is_caught_up() {
    // Steps 3 and 4 take 12 ms at 1x (5 ms deadlines): step 3 ends at 10.007 + 12 ms, 7.007 ms
    // late; step 4 at 34.007 ms, 14.007 ms past its 20 ms deadline; steps 5, 6, 7 (1 ms each)
    // end at 35, 36, 37.007 ms, still past 25, 30, 35 ms; step 8 ends at 38.007 < 40 ms.
    let mut sim = paper(0.1);
    let mut clock = Scripted {
        t: Duration::ZERO,
        calls: 0,
        cost: |call| match call {
            0 => Duration::ZERO,
            3 | 4 => 12 * MS,
            _ => MS,
        },
        oversleep: 7 * US,
    };
    let r = sim.run_paced(1.0, &mut clock).unwrap();
    assert_eq!((r.steps, r.missed), (20, 5));
    assert!(close(r.max_lateness, 14.007e-3), "{}", r.max_lateness);
    assert!(close(r.min_slack, 40e-3 - 38.007e-3), "{}", r.min_slack);
    // At 2x the deadlines come every 2.5 ms: 1 ms steps still fit.
    let mut sim = paper(0.1);
    let mut clock = Scripted {
        t: Duration::ZERO,
        calls: 0,
        cost: |call| if call == 0 { Duration::ZERO } else { MS },
        oversleep: Duration::ZERO,
    };
    let r = sim.run_paced(2.0, &mut clock).unwrap();
    assert_eq!(r.missed, 0);
    assert!(close(r.min_slack, 1.5e-3), "{}", r.min_slack);
    assert!(close(r.wall_time, 0.05 + 1e-3), "{}", r.wall_time);
}

#[test]
fn a_paced_run_records_the_same_run_as_an_unpaced_one() {
    let mut paced = paper(0.2);
    let mut clock = Scripted {
        t: Duration::ZERO,
        calls: 0,
        cost: |call| (call % 7) as u32 * MS,
        oversleep: 3 * US,
    };
    paced.run_paced(1.0, &mut clock).unwrap();
    let mut free = paper(0.2);
    free.run().unwrap();
    let (a, b) = (paced.into_result(), free.into_result());
    assert_eq!(a.rows, b.rows);
    assert_eq!(a.series.q, b.series.q);
    assert_eq!(a.series.f_n, b.series.f_n);
}

#[test]
fn the_factor_must_be_positive_and_finite() {
    for factor in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let mut clock = Scripted {
            t: Duration::ZERO,
            calls: 0,
            cost: |_| Duration::ZERO,
            oversleep: Duration::ZERO,
        };
        let e = paper(0.1).run_paced(factor, &mut clock).unwrap_err();
        assert!(matches!(e, Error::InvalidParameter { .. }), "{factor}: {e}");
    }
}
