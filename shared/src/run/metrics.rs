//! The figures of a run's summary, computed from ground truth (and the estimate for its error).
//!
//! Attitude figures are taken over the walking phase (time ≥ start-up), in degrees; travel along
//! the world x axis in metres.

use crate::paper::trajectory::GaitSchedule;
use crate::robot::LegId;

/// One row of ground truth: time (s), body position (m) and attitude (deg).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TruthRow {
    pub time: f64,
    pub position: [f64; 3],
    pub roll_deg: f64,
    pub pitch_deg: f64,
    pub yaw_deg: f64,
}

/// One row of the estimate: time (s), attitude (deg) and horizontal velocity (world, m/s).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EstimateRow {
    pub time: f64,
    pub roll_deg: f64,
    pub pitch_deg: f64,
    pub velocity_xy: [f64; 2],
}

impl From<&crate::data::logs::TruthRecord> for TruthRow {
    fn from(r: &crate::data::logs::TruthRecord) -> Self {
        TruthRow {
            time: r.time_s,
            position: r.position_m,
            roll_deg: r.roll_deg,
            pitch_deg: r.pitch_deg,
            yaw_deg: r.yaw_deg,
        }
    }
}

impl From<&crate::data::logs::EstimateRecord> for EstimateRow {
    fn from(r: &crate::data::logs::EstimateRecord) -> Self {
        EstimateRow {
            time: r.time_s,
            roll_deg: r.roll_deg,
            pitch_deg: r.pitch_deg,
            velocity_xy: [r.velocity_mps[0], r.velocity_mps[1]],
        }
    }
}

/// Half the window of the central difference that gives the true velocity from positions, ticks
/// (±10 at 1 kHz: 20 ms, over which a stance foot's impact has passed).
pub const VELOCITY_HALF_WINDOW: usize = 10;

/// The attitude and travel figures of a run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunFigures {
    pub fell: bool,
    pub pitch_p2p_deg: f64,
    pub roll_p2p_deg: f64,
    /// Yaw at the end of walking minus yaw at its start.
    pub yaw_drift_deg: f64,
    pub pitch_max_abs_deg: f64,
    pub roll_max_abs_deg: f64,
    pub travel_m: f64,
    pub ideal_travel_m: f64,
    /// RMS of the roll and pitch estimate errors together, over the walking phase.
    pub estimator_attitude_rmse_deg: f64,
    /// RMS of the estimated body velocity's x and y errors, m/s, over the walking phase, against
    /// the central difference of the true position over ±[`VELOCITY_HALF_WINDOW`] ticks.
    pub estimator_velocity_rmse_mps: [f64; 2],
    /// Yaw at the end of walking minus yaw at its start, unwrapped (a full turn is 360°), deg.
    pub heading_change_deg: f64,
}

/// When a run counts as a fall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FallCriteria {
    /// Body height below this is a fall, m (we use half the nominal height).
    pub min_height: f64,
    /// |roll| or |pitch| above this is a fall, deg.
    pub max_tilt_deg: f64,
}

/// Figures over `truth` rows with time ≥ `startup` (s); `ideal_speed` in m/s.
pub fn run_figures(
    truth: &[TruthRow],
    estimate: &[EstimateRow],
    startup: f64,
    ideal_speed: f64,
    fall: FallCriteria,
) -> RunFigures {
    let fell = truth.iter().any(|r| {
        r.position[2] < fall.min_height || r.roll_deg.abs() > fall.max_tilt_deg || r.pitch_deg.abs() > fall.max_tilt_deg
    });
    let walking: Vec<&TruthRow> = truth.iter().filter(|r| r.time >= startup).collect();
    let (Some(first), Some(last)) = (walking.first(), walking.last()) else {
        return RunFigures { fell, ..Default::default() };
    };
    let p2p = |f: fn(&TruthRow) -> f64| {
        let (lo, hi) =
            walking.iter().map(|r| f(r)).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
        hi - lo
    };
    let max_abs = |f: fn(&TruthRow) -> f64| walking.iter().map(|r| f(r).abs()).fold(0.0, f64::max);
    // Estimate rows are matched to truth rows by time (both one per tick).
    let (mut squared, mut velocity_squared) = (0.0, [0.0; 2]);
    let (mut n, mut n_velocity) = (0usize, 0usize);
    let mut j = 0usize;
    let w = VELOCITY_HALF_WINDOW;
    let first_walking = truth.len() - walking.len();
    for (i, r) in walking.iter().enumerate() {
        while j < estimate.len() && estimate[j].time < r.time - 1e-9 {
            j += 1;
        }
        if let Some(e) = estimate.get(j) {
            if (e.time - r.time).abs() < 1e-9 {
                squared += (e.roll_deg - r.roll_deg).powi(2) + (e.pitch_deg - r.pitch_deg).powi(2);
                n += 2;
                let k = first_walking + i;
                if k >= w && k + w < truth.len() {
                    let (before, after) = (&truth[k - w], &truth[k + w]);
                    for (a, squared) in velocity_squared.iter_mut().enumerate() {
                        let v = (after.position[a] - before.position[a]) / (after.time - before.time);
                        *squared += (e.velocity_xy[a] - v).powi(2);
                    }
                    n_velocity += 1;
                }
            }
        }
    }
    RunFigures {
        fell,
        pitch_p2p_deg: p2p(|r| r.pitch_deg),
        roll_p2p_deg: p2p(|r| r.roll_deg),
        yaw_drift_deg: last.yaw_deg - first.yaw_deg,
        pitch_max_abs_deg: max_abs(|r| r.pitch_deg),
        roll_max_abs_deg: max_abs(|r| r.roll_deg),
        travel_m: last.position[0] - first.position[0],
        ideal_travel_m: ideal_speed * (last.time - first.time),
        estimator_attitude_rmse_deg: if n > 0 { (squared / n as f64).sqrt() } else { f64::NAN },
        estimator_velocity_rmse_mps: velocity_squared.map(|s| {
            if n_velocity > 0 {
                (s / n_velocity as f64).sqrt()
            } else {
                f64::NAN
            }
        }),
        heading_change_deg: walking
            .windows(2)
            .map(|w| (w[1].yaw_deg - w[0].yaw_deg + 180.0).rem_euclid(360.0) - 180.0)
            .sum(),
    }
}

/// Length of the body's horizontal path from `from` (s) to the end, m, its position sampled every
/// `sample` s (a gait period steps over the body's sway within the cycle) and at the end.
pub fn path_length(truth: &[TruthRow], from: f64, sample: f64) -> f64 {
    let rows: Vec<&TruthRow> = truth.iter().filter(|r| r.time >= from).collect();
    let (Some(first), Some(last)) = (rows.first(), rows.last()) else { return 0.0 };
    let (mut length, mut at) = (0.0, *first);
    for r in &rows {
        if r.time - at.time >= sample - 1e-9 || std::ptr::eq(*r, *last) {
            length += (r.position[0] - at.position[0]).hypot(r.position[1] - at.position[1]);
            at = r;
        }
    }
    length
}

/// How high each swing lifted its foot, per leg (lf, rf, lh, rh) in the order of the swings, m:
/// the highest the foot-sphere centre rose over a swing window of `schedule` above the lowest
/// it was over the stance before it (the start-up stand included). On flat ground that is the
/// foot's clearance. Windows are at gait time `time − startup` (s), so this holds for a run
/// whose gait's clock ran on from the start (no stand, no restart); a swing needs its whole
/// window in the rows.
pub fn swing_lifts(times: &[f64], foot_heights: &[[f64; 4]], schedule: &GaitSchedule, startup: f64) -> [Vec<f64>; 4] {
    let swing_time = schedule.gait.swing_time();
    let mut lifts: [Vec<f64>; 4] = Default::default();
    for leg in LegId::ALL {
        let i = leg as usize;
        let (mut stance_low, mut swing_high, mut in_swing) = (f64::INFINITY, f64::NEG_INFINITY, false);
        for (&t, z) in times.iter().zip(foot_heights) {
            let z = z[i];
            let gait_time = t - startup;
            // A millionth of a tick's rounding decides the window a tick falls in.
            let swinging = gait_time >= -1e-9 && schedule.leg_cycle_time(leg, gait_time.max(0.0) + 1e-9) < swing_time;
            match (in_swing, swinging) {
                (false, true) => swing_high = z,
                (true, true) => swing_high = swing_high.max(z),
                (true, false) => {
                    if stance_low.is_finite() {
                        lifts[i].push(swing_high - stance_low);
                    }
                    stance_low = z;
                }
                (false, false) => stance_low = stance_low.min(z),
            }
            in_swing = swinging;
        }
    }
    lifts
}

/// The median of `values` (the mean of the middle two for an even count); NaN for none.
pub fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    match n {
        0 => f64::NAN,
        _ if n % 2 == 1 => values[n / 2],
        _ => 0.5 * (values[n / 2 - 1] + values[n / 2]),
    }
}

/// Percentile `p` in [0, 1] of sorted values (nearest rank); 0 for none.
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    sorted[((sorted.len() - 1) as f64 * p.clamp(0.0, 1.0)).round() as usize]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows() -> Vec<TruthRow> {
        (0..=1000)
            .map(|k| {
                let t = k as f64 * 0.01;
                TruthRow {
                    time: t,
                    position: [0.05 * t, 0.0, 0.2],
                    roll_deg: 0.5 * (t * 6.0).sin(),
                    pitch_deg: 2.0 * (t * 3.0).cos(),
                    yaw_deg: 0.1 * t,
                }
            })
            .collect()
    }

    const FALL: FallCriteria = FallCriteria { min_height: 0.1, max_tilt_deg: 30.0 };

    #[test]
    fn figures_of_known_signals() {
        let truth = rows();
        // The body moves at 0.05 m/s along x; the estimate says (0.06, −0.02) m/s.
        let estimate: Vec<EstimateRow> = truth
            .iter()
            .map(|r| EstimateRow {
                time: r.time,
                roll_deg: r.roll_deg + 0.3,
                pitch_deg: r.pitch_deg - 0.4,
                velocity_xy: [0.06, -0.02],
            })
            .collect();
        let f = run_figures(&truth, &estimate, 0.5, 0.06, FALL);
        assert!(!f.fell);
        assert!((f.roll_p2p_deg - 1.0).abs() < 1e-3, "{f:?}");
        assert!((f.pitch_p2p_deg - 4.0).abs() < 1e-3);
        assert!((f.pitch_max_abs_deg - 2.0).abs() < 1e-3);
        assert!((f.yaw_drift_deg - 0.95).abs() < 1e-9);
        assert!((f.travel_m - 0.05 * 9.5).abs() < 1e-9);
        assert!((f.ideal_travel_m - 0.06 * 9.5).abs() < 1e-9);
        // sqrt((0.3² + 0.4²) / 2)
        assert!((f.estimator_attitude_rmse_deg - (0.125f64).sqrt()).abs() < 1e-9);
        let [vx, vy] = f.estimator_velocity_rmse_mps;
        assert!((vx - 0.01).abs() < 1e-9 && (vy - 0.02).abs() < 1e-9, "{vx} {vy}");
    }

    #[test]
    fn a_turn_through_the_wrap_counts_whole_and_the_path_of_a_circle_is_its_arc() {
        // 1.5 turns on a circle of 0.5 m radius over 10 s, yaw reported in (−180, 180].
        let truth: Vec<TruthRow> = (0..=10_000)
            .map(|k| {
                let t = k as f64 * 1e-3;
                let a = 1.5 * std::f64::consts::TAU * t / 10.0;
                let yaw = (a.to_degrees() + 180.0).rem_euclid(360.0) - 180.0;
                TruthRow {
                    time: t,
                    position: [0.5 * a.sin(), 0.5 * (1.0 - a.cos()), 0.2],
                    yaw_deg: yaw,
                    ..Default::default()
                }
            })
            .collect();
        let f = run_figures(&truth, &[], 0.0, 0.06, FALL);
        assert!((f.heading_change_deg - 540.0).abs() < 1e-6, "{}", f.heading_change_deg);
        let arc = 0.5 * 1.5 * std::f64::consts::TAU;
        let length = path_length(&truth, 0.0, 0.1);
        assert!((length - arc).abs() < 1e-3 * arc, "{length} against {arc}");
        assert!((path_length(&truth, 5.0, 0.1) - arc / 2.0).abs() < 1e-3 * arc);
        assert!(f.yaw_drift_deg.abs() <= 180.0, "the plain difference wraps: {}", f.yaw_drift_deg);
    }

    #[test]
    fn falls_are_detected() {
        let mut truth = rows();
        truth[700].position[2] = 0.05;
        assert!(run_figures(&truth, &[], 0.5, 0.06, FALL).fell);
        let mut truth = rows();
        truth[10].roll_deg = -31.0;
        assert!(run_figures(&truth, &[], 0.5, 0.06, FALL).fell);
    }

    /// A foot that rises 10 mm on a sine over each swing window and rests at 20 mm between is
    /// measured at 10 mm a swing, each swing once; the swing under way at the end is left out.
    #[test]
    fn swing_lifts_of_a_known_trot() {
        use crate::paper::trajectory::QuinticGait;
        let schedule = GaitSchedule::trot(QuinticGait { step_length: 0.03, step_height: 0.01, period: 0.4, duty: 0.5 });
        let times: Vec<f64> = (0..=2100).map(|k| k as f64 * 1e-3).collect();
        let heights: Vec<[f64; 4]> = times
            .iter()
            .map(|&t| {
                std::array::from_fn(|i| {
                    let c = if t < 0.5 { 1.0 } else { schedule.leg_cycle_time(LegId::ALL[i], t - 0.5) };
                    0.02 + if c < 0.2 { 0.01 * (std::f64::consts::PI * c / 0.2).sin() } else { 0.0 }
                })
            })
            .collect();
        let lifts = swing_lifts(&times, &heights, &schedule, 0.5);
        // 1.6 s of gait: lf and rh swing at 0, 0.4, 0.8, 1.2 (whole), rf and lh at 0.2 … 1.4 (the last ends at 1.6 = the end).
        assert_eq!(lifts.each_ref().map(Vec::len), [4, 4, 4, 4], "{lifts:?}");
        for l in lifts.iter().flatten() {
            assert!((l - 0.01).abs() < 1e-6, "{l}");
        }
        let cut = swing_lifts(&times[..2000], &heights[..2000], &schedule, 0.5);
        assert_eq!(cut.each_ref().map(Vec::len), [4, 3, 3, 4], "a swing cut short is not counted");
    }

    #[test]
    fn percentiles() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 0.5), 51.0);
        assert_eq!(percentile(&v, 1.0), 100.0);
        assert_eq!(percentile(&[], 0.5), 0.0);
    }
}

/// Latencies in 1-µs bins up to 20 ms (and an overflow bin), with the exact maximum: percentiles
/// of a run of any length in fixed memory.
#[derive(Debug, Clone)]
pub struct LatencyHistogram {
    bins: Vec<u64>,
    count: u64,
    max_ns: u64,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self::new()
    }
}

impl LatencyHistogram {
    /// Bins of 1 µs from 0 to 20 ms; later ones fall in the last bin.
    pub const BINS: usize = 20_000;

    pub fn new() -> Self {
        LatencyHistogram { bins: vec![0; Self::BINS + 1], count: 0, max_ns: 0 }
    }

    pub fn record_ns(&mut self, ns: u64) {
        self.bins[((ns / 1000) as usize).min(Self::BINS)] += 1;
        self.count += 1;
        self.max_ns = self.max_ns.max(ns);
    }

    pub fn count(&self) -> u64 {
        self.count
    }

    /// p50, p99, p99.9 and the maximum, µs, as the stats files carry them.
    pub fn summary_us(&self) -> crate::data::stats::LatencyUs {
        crate::data::stats::LatencyUs {
            p50: self.percentile_us(0.5),
            p99: self.percentile_us(0.99),
            p999: self.percentile_us(0.999),
            max: self.percentile_us(1.0),
        }
    }

    /// The `p`-quantile (0..=1), µs: the middle of its 1-µs bin (the exact maximum for p = 1,
    /// and never above it); 0 when empty.
    pub fn percentile_us(&self, p: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let max_us = self.max_ns as f64 / 1e3;
        if p >= 1.0 {
            return max_us;
        }
        // The same rank as sorting every sample and taking index round((n − 1)·p).
        let rank = ((self.count - 1) as f64 * p.max(0.0)).round() as u64;
        let mut seen = 0;
        for (i, &n) in self.bins.iter().enumerate() {
            seen += n;
            if seen > rank {
                return (i as f64 + 0.5).min(max_us);
            }
        }
        max_us
    }
}

#[cfg(test)]
mod latency_tests {
    use super::LatencyHistogram;

    #[test]
    fn percentiles_agree_with_sorting_to_the_bin() {
        let mut h = LatencyHistogram::new();
        let samples: Vec<u64> = (0..10_000u64).map(|i| 50_000 + (i * 7919) % 300_000).collect();
        for &s in &samples {
            h.record_ns(s);
        }
        let mut sorted = samples.clone();
        sorted.sort_unstable();
        for p in [0.0, 0.5, 0.99, 0.999] {
            let exact = sorted[((sorted.len() - 1) as f64 * p).round() as usize] as f64 / 1e3;
            assert!((h.percentile_us(p) - exact).abs() <= 0.5 + 1e-9, "p{p}: {} vs {exact}", h.percentile_us(p));
        }
        assert_eq!(h.percentile_us(1.0), *sorted.last().unwrap() as f64 / 1e3);
        h.record_ns(60_000_000);
        assert_eq!(h.percentile_us(1.0), 60_000.0, "beyond the bins the maximum is still exact");
        assert_eq!(LatencyHistogram::new().percentile_us(0.5), 0.0);
    }
}
