//! The integrity targets of issue 15, measured: simulates fault-free traffic and the
//! single-fault cases with the scenario's `[faults]`, runs the per-fix checks and the
//! per-RSU monitor, and prints the table of `docs/integrity.md`.
//!
//! ```sh
//! cargo run --release -p cv2x-integrity --example fault_table -- --runs 100
//! cargo run --release -p cv2x-integrity --example fault_table -- --runs 1500 --clean-only
//! ```
//!
//! Setup (stated in the doc): environment (i) `elevated`, a 600 m road, 15 vehicles one
//! every 2 s (30 s of traffic), Δt = 0.5 s, N = 3 (the preset) and N = 5 nearest RSUs,
//! the oracle γᵢ (true deployment), fixes started from the vehicle's previous ML fix
//! and from the SDP fix, the better of the two.

use cv2x_integrity::{CusumConfig, FixStatus, Integrity, IntegrityConfig, RsuMonitor};
use cv2x_rss_model::{Epoch, Position, RsuId};
use cv2x_scenario::{BiasedRsu, DisplacedRsu, FaultConfig, Scenario, Simulation, Spoofer, simulate};
use cv2x_sdp_coarse::SdpEstimator;

/// One case of the table.
#[derive(Clone, Copy)]
enum Case {
    Clean,
    Displaced,
    Biased,
    Spoofed,
}

impl Case {
    fn name(self) -> &'static str {
        match self {
            Case::Clean => "fault-free",
            Case::Displaced => "displaced 20 m",
            Case::Biased => "biased +6 dB",
            Case::Spoofed => "spoofer 30 m away",
        }
    }
}

/// What one run measured.
#[derive(Default, Clone)]
struct Tally {
    runs: usize,
    fixes: usize,
    fix_alarms: usize,
    faulty_fixes: usize,
    faulty_fix_alarms: usize,
    excluded_right: usize,
    sq_raw: f64,
    sq_fde: f64,
    sq_mon: f64,
    pl_bounded: usize,
    hmi: usize,
    faulty_pl_bounded: usize,
    faulty_hmi: usize,
    detected_30s: usize,
    delay_sum: f64,
    wrong_alarms: usize,
    first_right: usize,
    rsu_hours: f64,
}

impl Tally {
    fn add(&mut self, o: &Tally) {
        self.runs += o.runs;
        self.fixes += o.fixes;
        self.fix_alarms += o.fix_alarms;
        self.faulty_fixes += o.faulty_fixes;
        self.faulty_fix_alarms += o.faulty_fix_alarms;
        self.excluded_right += o.excluded_right;
        self.sq_raw += o.sq_raw;
        self.sq_fde += o.sq_fde;
        self.sq_mon += o.sq_mon;
        self.pl_bounded += o.pl_bounded;
        self.hmi += o.hmi;
        self.faulty_pl_bounded += o.faulty_pl_bounded;
        self.faulty_hmi += o.faulty_hmi;
        self.detected_30s += o.detected_30s;
        self.delay_sum += o.delay_sum;
        self.wrong_alarms += o.wrong_alarms;
        self.first_right += o.first_right;
        self.rsu_hours += o.rsu_hours;
    }
}

fn scenario(n: u32, case: Case, faulty: RsuId, faulty_at: Position) -> Result<Scenario, Box<dyn std::error::Error>> {
    let mut s = Scenario::preset("elevated")?
        .with_road_length_m(600.0)?
        .with_vehicles(15)?
        .with_dt_s(0.5)?
        .with_hearing(Some(n), None)?;
    s.faults = match case {
        Case::Clean => FaultConfig::default(),
        Case::Displaced => FaultConfig {
            displaced: vec![DisplacedRsu { rsu: faulty, dx_m: 20.0, dy_m: 0.0, onset_s: 0.0 }],
            ..Default::default()
        },
        Case::Biased => {
            FaultConfig { biased: vec![BiasedRsu { rsu: faulty, bias_db: 6.0, onset_s: 0.0 }], ..Default::default() }
        }
        Case::Spoofed => FaultConfig {
            spoofers: vec![Spoofer {
                rsu: faulty,
                x_m: faulty_at.x + 30.0,
                y_m: faulty_at.y,
                power_offset_db: 0.0,
                onset_s: 0.0,
            }],
            ..Default::default()
        },
    };
    s.validate()?;
    Ok(s)
}

struct Fix {
    time_s: f64,
    truth: Position,
    epoch: Epoch,
    raw: Position,
    fde: Position,
    status: FixStatus,
    pl: f64,
    rsus: Vec<RsuId>,
    z: Vec<f64>,
}

fn truth_at(sim: &Simulation, epoch: &Epoch) -> Option<Position> {
    let rows = sim.truth_of(epoch.vehicle);
    let k = rows.partition_point(|r| r.time_s < epoch.time_s - 1e-6);
    rows.get(k).filter(|r| (r.time_s - epoch.time_s).abs() < 1e-6).map(|r| r.position)
}

fn run(
    case: Case,
    n: u32,
    seed: u64,
    integrity: &Integrity,
    cusum: CusumConfig,
    gate_m: f64,
) -> Result<(Tally, f64), Box<dyn std::error::Error>> {
    let base = Scenario::preset("elevated")?.with_road_length_m(600.0)?;
    let rsus = base.road.rsus();
    // The faulty RSU: the one nearest (L1) to (150, 0), RSU 5 at (150, 15).
    let target = rsus
        .iter()
        .min_by(|a, b| {
            let da = (a.position.x - 150.0).abs() + a.position.y.abs();
            let db = (b.position.x - 150.0).abs() + b.position.y.abs();
            da.total_cmp(&db)
        })
        .ok_or("no RSU")?;
    let s = scenario(n, case, target.id, target.position)?;
    let sim = simulate(&s, seed)?;
    let sdp = SdpEstimator::default();
    let mut fixes: Vec<Fix> = Vec::new();
    let mut last: Option<(cv2x_rss_model::VehicleId, Position)> = None;
    for snap in &sim.snapshots {
        let epoch = sim.true_deployment.resolve(snap)?;
        if epoch.observations.len() < 3 {
            continue;
        }
        let Some(truth) = truth_at(&sim, &epoch) else { continue };
        let mut starts = Vec::with_capacity(2);
        if let Some((mac, p)) = last
            && mac == epoch.vehicle
        {
            starts.push(p);
        }
        if let Ok(f) = sdp.solve(&epoch) {
            starts.push(f.position);
        }
        let check = match integrity.check_from(&epoch, &starts) {
            Ok(c) => c,
            Err(_) => {
                last = None;
                continue;
            }
        };
        last = Some((epoch.vehicle, check.full.position));
        fixes.push(Fix {
            time_s: epoch.time_s,
            truth,
            raw: check.full.position,
            fde: check.position,
            status: check.status,
            pl: check.protection_level_m,
            rsus: check.full.rsus.clone(),
            // The monitor is fed by well-conditioned fixes only: a poor geometry (the
            // road's ends, a mirror-image minimum) carries a nonlinear bias that repeats
            // for every vehicle and would accumulate in the CUSUM like a fault.
            z: if check.fault_free_pl_m <= gate_m { check.full.normalized.clone() } else { Vec::new() },
            epoch,
        });
    }
    // The monitor sees every residual in time order, over all vehicles.
    let mut samples: Vec<(f64, RsuId, f64)> = fixes
        .iter()
        .flat_map(|f| f.rsus.iter().zip(&f.z).map(move |(&r, &z)| (f.time_s, r, z.clamp(-4.0, 4.0))))
        .collect();
    samples.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut monitor = RsuMonitor::new(cusum)?;
    for &(t, r, z) in &samples {
        monitor.observe(t, r, z)?;
    }
    let report = monitor.report();
    let faulty = target.id;
    let is_faulty_case = !matches!(case, Case::Clean);
    let mut t = Tally { runs: 1, ..Default::default() };
    // RSU-hours: each RSU from its first to its last sample.
    let mut span: std::collections::BTreeMap<RsuId, (f64, f64)> = std::collections::BTreeMap::new();
    for &(time, r, _) in &samples {
        let e = span.entry(r).or_insert((time, time));
        e.1 = time;
    }
    t.rsu_hours = span.values().map(|(a, b)| (b - a) / 3600.0).sum();
    let first_heard = samples.iter().find(|s| s.1 == faulty).map(|s| s.0);
    for h in &report {
        if h.suspected() && (!is_faulty_case || h.rsu != faulty) {
            t.wrong_alarms += 1;
        }
        if is_faulty_case
            && h.rsu == faulty
            && let (Some(a), Some(f)) = (h.alarm_s, first_heard)
            && a - f <= 30.0
        {
            t.detected_30s += 1;
            t.delay_sum += a - f;
        }
    }
    // Monitor exclusion leaves out the first RSU to alarm only: a fault pulls the fixes
    // and so the residuals of its neighbours, which alarm later.
    let suspected: Vec<(RsuId, f64)> = report
        .iter()
        .filter_map(|h| h.alarm_s.map(|a| (h.rsu, a)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .into_iter()
        .collect();
    if is_faulty_case && suspected.first().is_some_and(|s| s.0 == faulty) {
        t.first_right += 1;
    }
    for f in &fixes {
        let involves = is_faulty_case && f.rsus.contains(&faulty);
        let err = nalgebra::distance(&f.fde, &f.truth);
        t.fixes += 1;
        t.sq_raw += nalgebra::distance(&f.raw, &f.truth).powi(2);
        t.sq_fde += err * err;
        let alarm = f.status != FixStatus::Nominal;
        t.fix_alarms += usize::from(alarm);
        let bounded = err <= f.pl;
        t.pl_bounded += usize::from(bounded);
        t.hmi += usize::from(!bounded && f.status != FixStatus::Alarm);
        if involves {
            t.faulty_fixes += 1;
            t.faulty_fix_alarms += usize::from(alarm);
            t.excluded_right += usize::from(f.status == FixStatus::Excluded(faulty));
            t.faulty_pl_bounded += usize::from(bounded);
            t.faulty_hmi += usize::from(!bounded && f.status != FixStatus::Alarm);
        }
        // Monitor exclusion: RSUs suspected before this fix are left out when three remain.
        let drop: Vec<RsuId> = suspected.iter().filter(|(_, a)| *a < f.time_s).map(|(r, _)| *r).collect();
        let mut pos = f.fde;
        if !drop.is_empty() {
            let mut e = f.epoch.clone();
            e.observations.retain(|o| !drop.contains(&o.rsu));
            if e.observations.len() >= 3
                && let Ok(c) = integrity.check(&e, f.raw)
            {
                pos = c.position;
            }
        }
        t.sq_mon += nalgebra::distance(&pos, &f.truth).powi(2);
    }
    let rate = samples.len() as f64 / t.rsu_hours.max(1e-9);
    Ok((t, rate))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let runs: u64 = match args.iter().position(|a| a == "--runs") {
        Some(i) => args.get(i + 1).ok_or("--runs needs a number")?.parse()?,
        None => 10,
    };
    // The CUSUM's reference value k (σ units): 1.0 by default, see docs/integrity.md.
    let drift: f64 = match args.iter().position(|a| a == "--drift") {
        Some(i) => args.get(i + 1).ok_or("--drift needs a number")?.parse()?,
        None => 1.0,
    };
    // `--clean-only`: the fault-free case alone (a long false-alarm run).
    let clean_only = args.iter().any(|a| a == "--clean-only");
    // Fixes whose fault-free PL exceeds this (m) do not feed the monitor.
    let gate_m: f64 = match args.iter().position(|a| a == "--gate-m") {
        Some(i) => args.get(i + 1).ok_or("--gate-m needs a number")?.parse()?,
        None => 40.0,
    };
    let config = IntegrityConfig { extra_noise_db: 0.5, ..Default::default() };
    let integrity = Integrity::new(config)?;
    println!("runs per case: {runs}; p_fa per fix {:.0e}, integrity risk {:.0e}", config.p_fa, config.integrity_risk);
    println!();
    println!(
        "| N | case | fixes | fix alarms | alarms on faulty fixes | right exclusions | RSU detected ≤ 30 s | mean delay (s) | other-RSU alarms (per 100 RSU-h) | RMSE raw / FDE / +monitor (m) | PL bounds (all / faulty fixes) | HMI (all / faulty) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for n in [3_u32, 5] {
        // The monitor's threshold: 10⁻³ false alarms per RSU-hour (10× below the target)
        // at the sample rate the fault-free traffic gives (measured on seed 0).
        let (_, rate) = run(Case::Clean, n, 0, &integrity, CusumConfig::default(), gate_m)?;
        let cusum = CusumConfig::for_false_alarm_rate(drift, rate, 1e-3)?;
        let mut clean_rmse = 0.0;
        let cases: &[Case] =
            if clean_only { &[Case::Clean] } else { &[Case::Clean, Case::Displaced, Case::Biased, Case::Spoofed] };
        for &case in cases {
            let seeds: Vec<u64> = (1..=runs).collect();
            let tallies: Vec<Tally> = std::thread::scope(|scope| {
                let handles: Vec<_> = seeds
                    .chunks(seeds.len().div_ceil(2).max(1))
                    .map(|chunk| {
                        let integrity = &integrity;
                        scope.spawn(move || {
                            let mut t = Tally::default();
                            for &seed in chunk {
                                match run(case, n, seed, integrity, cusum, gate_m) {
                                    Ok((r, _)) => t.add(&r),
                                    Err(e) => eprintln!("seed {seed}: {e}"),
                                }
                            }
                            t
                        })
                    })
                    .collect();
                handles.into_iter().filter_map(|h| h.join().ok()).collect()
            });
            let mut t = Tally::default();
            for x in &tallies {
                t.add(x);
            }
            let fixes = t.fixes.max(1) as f64;
            let rmse = |sq: f64| (sq / fixes).sqrt();
            if matches!(case, Case::Clean) {
                clean_rmse = rmse(t.sq_raw);
            }
            let ff = t.faulty_fixes.max(1) as f64;
            let (det, other) = if matches!(case, Case::Clean) {
                ("—".to_owned(), format!("{} ({:.2})", t.wrong_alarms, 100.0 * t.wrong_alarms as f64 / t.rsu_hours))
            } else {
                (
                    format!("{}/{} (first alarm: {}/{})", t.detected_30s, t.runs, t.first_right, t.runs),
                    format!("{} ({:.2})", t.wrong_alarms, 100.0 * t.wrong_alarms as f64 / t.rsu_hours),
                )
            };
            println!(
                "| {n} | {} | {} | {:.4} | {} | {} | {det} | {} | {other} | {:.2} / {:.2} / {:.2} ({:.2}× clean) | {:.4} / {} | {:.4} / {} |",
                case.name(),
                t.fixes,
                t.fix_alarms as f64 / fixes,
                if t.faulty_fixes > 0 { format!("{:.3}", t.faulty_fix_alarms as f64 / ff) } else { "—".into() },
                if t.faulty_fixes > 0 { format!("{:.3}", t.excluded_right as f64 / ff) } else { "—".into() },
                if t.detected_30s > 0 { format!("{:.1}", t.delay_sum / t.detected_30s as f64) } else { "—".into() },
                rmse(t.sq_raw),
                rmse(t.sq_fde),
                rmse(t.sq_mon),
                rmse(t.sq_mon) / clean_rmse.max(1e-9),
                t.pl_bounded as f64 / fixes,
                if t.faulty_fixes > 0 { format!("{:.4}", t.faulty_pl_bounded as f64 / ff) } else { "—".into() },
                t.hmi as f64 / fixes,
                if t.faulty_fixes > 0 { format!("{:.4}", t.faulty_hmi as f64 / ff) } else { "—".into() },
            );
        }
        println!(
            "<!-- N = {n}: CUSUM k = {drift}, h = {:.2} (samples per RSU-hour {rate:.0}), monitor fed by fixes with PL0 <= {gate_m} m -->",
            cusum.threshold
        );
    }
    Ok(())
}
