//! Behaviour of the three deployment models: the paper's printed times, the exact modal
//! solution, energy conservation, n = 1 equivalence, small-motion agreement, locking on both
//! sides of the snap-fit threshold, the fold stop, and sampling.

use std::f64::consts::{FRAC_PI_2, PI};

use morphwing_wing::linear::{LinearChain, paper_chain_free_times};
use morphwing_wing::model::{Coupled, PaperChain};
use morphwing_wing::{EventKind, LockState, Model, SimOptions, WingParams, WingPhase, simulate};

const FREE: SimOptions = SimOptions { lock: false };
const LOCK: SimOptions = SimOptions { lock: true };

fn times(d: &morphwing_wing::Deployment) -> Vec<f64> {
    d.units
        .iter()
        .map(|u| u.lock_time_s.expect("unit reached equilibrium"))
        .collect()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// Paper 3.2, printed "from the free end to the fixed end" (tip first); ours are root first.
#[test]
fn paper_chain_reproduces_printed_times() {
    let p = WingParams::default();
    let t1 = times(&simulate(&p, Model::PaperChain, 1, FREE).unwrap());
    assert!(rel(t1[0], 0.1570) < 1e-9, "{t1:?}");
    let t2 = times(&simulate(&p, Model::PaperChain, 2, FREE).unwrap());
    assert!(rel(t2[1], 0.1916) < 0.01, "tip {t2:?}"); // 0.19075: 0.44 % below
    assert!(rel(t2[0], 0.2640) < 0.01, "root {t2:?}"); // 0.26404
    let t3 = times(&simulate(&p, Model::PaperChain, 3, FREE).unwrap());
    assert!(rel(t3[2], 0.1916) < 0.01, "tip {t3:?}"); // 0.19149
    assert!(rel(t3[1], 0.3029) < 0.01, "middle {t3:?}"); // 0.30277
    // The printed root time 0.3960 s is not reproduced (docs: a transposition of 0.3690 s).
    assert!(rel(t3[0], 0.3960) > 0.05, "root {t3:?}");
    assert!(rel(t3[0], 0.3690) < 0.001, "root {t3:?}"); // 0.36878
    // the tip deploys first, the time grows towards the root (paper 3.2)
    for n in 2..=6 {
        let t = times(&simulate(&p, Model::PaperChain, n, FREE).unwrap());
        assert!(t.windows(2).all(|w| w[0] > w[1]), "n={n}: {t:?}");
    }
}

/// With k/m = 100 s^-2 (t1 = pi/20 = 0.15708 s) the three-unit times round to the printed
/// four digits (with 0.3690 for the misprinted 0.3960): evidence for the paper's actual k/m.
#[test]
fn k_over_m_100_reproduces_three_unit_digits() {
    let mut p = WingParams::default();
    p.paper_chain.single_unit_time_s = PI / 20.0;
    let t3 = times(&simulate(&p, Model::PaperChain, 3, FREE).unwrap());
    let r4 = |x: f64| (x * 1e4).round() / 1e4;
    assert_eq!(
        [r4(t3[2]), r4(t3[1]), r4(t3[0])],
        [0.1916, 0.3029, 0.3690],
        "{t3:?}"
    );
}

#[test]
fn paper_chain_integration_matches_exact_modal_solution() {
    let p = WingParams::default();
    for n in 1..=6 {
        let d = simulate(&p, Model::PaperChain, n, FREE).unwrap();
        let exact = paper_chain_free_times(n, p.paper_chain.single_unit_time_s).unwrap();
        for (i, (a, b)) in times(&d).iter().zip(&exact).enumerate() {
            assert!((a - b).abs() < 1e-9, "n={n} unit {}: {a} vs {b}", i + 1);
        }
        // the whole dense trajectory against x(t) of the modal solution
        let chain = PaperChain::new(&p, n);
        let x0 = vec![-chain.initial_compression_m; n];
        let resp = chain
            .linear_chain()
            .free_response(&x0, &vec![0.0; n])
            .unwrap();
        let end = d.end_time_s();
        let mut worst: f64 = 0.0;
        for k in 0..=2000 {
            let t = end * k as f64 / 2000.0;
            let x = resp.displacement(t);
            let s = d.sample(t);
            for i in 0..n {
                worst = worst.max((s.units[i].displacement_m.unwrap() - x[i]).abs());
            }
        }
        assert!(worst < 1e-9 * chain.initial_compression_m, "n={n}: {worst}");
    }
}

/// The paper: "t of the n-2 units near the wing tip are the same as t of the corresponding
/// units when the number of units is n-1". Approximately only: the innermost of the compared
/// units differs by 0.39 % (n = 3), 0.63, 0.83, 0.97 % (n = 6) and beyond 1 % from n = 7 on;
/// the units further out agree ever more closely (a disturbance from the root has not reached
/// them yet when they first reach equilibrium).
#[test]
fn paper_claim_on_tip_units_is_approximate() {
    let t1 = 0.1570;
    let mut prev_innermost = 0.0;
    for n in 3..=9 {
        let tn = paper_chain_free_times(n, t1).unwrap();
        let tm = paper_chain_free_times(n - 1, t1).unwrap();
        // k-th unit from the tip (k = 0: tip); ours are root first
        let diff: Vec<f64> = (0..n - 2)
            .map(|k| rel(tn[n - 1 - k], tm[n - 2 - k]))
            .collect();
        let innermost = diff[n - 3];
        assert!(innermost > prev_innermost, "n={n}: {diff:?}");
        prev_innermost = innermost;
        if n <= 6 {
            assert!(innermost < 0.01 && innermost > 3e-3, "n={n}: {diff:?}");
        } else {
            assert!(innermost > 0.01, "n={n}: {diff:?}");
        }
        for k in 0..n - 3 {
            assert!(diff[k] < diff[k + 1] / 20.0 + 1e-13, "n={n}: {diff:?}");
        }
    }
}

fn check_energy(model: Model, n: usize, lock: bool, before_first_lock_only: bool) {
    let p = WingParams::default();
    let d = simulate(&p, model, n, SimOptions { lock }).unwrap();
    let e0 = d.energy_at(0.0).total_j();
    let first_lock = d
        .events
        .iter()
        .find(|e| matches!(e.kind, EventKind::Locked | EventKind::LockFailed))
        .map(|e| e.t_s)
        .unwrap_or(d.end_time_s());
    let end = if before_first_lock_only {
        first_lock
    } else {
        d.end_time_s()
    };
    let mut worst: f64 = 0.0;
    for k in 0..4000 {
        let t = end * k as f64 / 4000.0;
        let e = d.energy_at(t);
        let total = if before_first_lock_only {
            e.kinetic_j + e.potential_j
        } else {
            e.total_j()
        };
        worst = worst.max((total - e0).abs() / e0);
    }
    assert!(
        worst < 1e-8,
        "{model} n={n} lock={lock}: relative energy error {worst:e}"
    );
}

#[test]
fn energy_conserved_before_first_lock() {
    for model in Model::ALL {
        for n in [1, 2, 5] {
            check_energy(model, n, true, true);
            check_energy(model, n, false, true);
        }
    }
}

/// Through the whole run, T + V + (energy taken by locks and stop impacts) stays constant.
#[test]
fn energy_balance_through_locks() {
    for model in Model::ALL {
        check_energy(model, 5, true, false);
    }
}

#[test]
fn coupled_with_one_unit_is_the_nonlinear_model() {
    let p = WingParams::default();
    for lock in [true, false] {
        let a = simulate(&p, Model::Nonlinear, 1, SimOptions { lock }).unwrap();
        let b = simulate(&p, Model::Coupled, 1, SimOptions { lock }).unwrap();
        let (ta, tb) = (
            a.units[0].lock_time_s.unwrap(),
            b.units[0].lock_time_s.unwrap(),
        );
        assert!((ta - tb).abs() < 1e-12, "{ta} {tb}");
        let (ea, eb) = (
            a.units[0].lock_kinetic_energy_j.unwrap(),
            b.units[0].lock_kinetic_energy_j.unwrap(),
        );
        assert!(rel(ea, eb) < 1e-10, "{ea} {eb}");
        // up to just before the end (at the lock instant itself the two lock times may differ
        // in the last bit, which flips the rate to 0 in one of them only)
        for k in 0..=500 {
            let t = (1.0 - 1e-9) * a.end_time_s() * k as f64 / 500.0;
            let (sa, sb) = (a.sample(t), b.sample(t));
            assert!(
                (sa.units[0].theta_rad - sb.units[0].theta_rad).abs() < 1e-10,
                "t={t}"
            );
            assert!(
                (sa.units[0].theta_rate_rad_s - sb.units[0].theta_rate_rad_s).abs() < 1e-8,
                "t={t}"
            );
        }
    }
}

/// The single unit: energy conservation gives the kinetic energy at theta = 0 in closed form,
/// K theta0^2 (eq. (23)), and the deployment time is of the paper's order (0.157 s).
#[test]
fn single_unit_lock_energy_and_time() {
    let p = WingParams::default();
    let d = simulate(&p, Model::Nonlinear, 1, LOCK).unwrap();
    let u = &d.units[0];
    let v0 = p.potential_coefficient_n_m_per_rad() * FRAC_PI_2 * FRAC_PI_2;
    assert!(rel(u.lock_kinetic_energy_j.unwrap(), v0) < 1e-9);
    let t = u.lock_time_s.unwrap();
    assert!(t > 0.157 / 2.0 && t < 0.157 * 2.0, "{t}");
    assert_eq!(u.lock_state, LockState::Locked);
}

/// For small motions about the expanded state the coupled model agrees with its linearisation
/// (M(0), 2K): the linear chain built from the equivalent stiffness and mass. Its units
/// decouple (the rib spacing is stationary at theta = 0), so every unit's first equilibrium
/// time is the quarter period pi / (2 w0), w0^2 = K / (m2 l^2).
#[test]
fn coupled_small_motion_agrees_with_linear_chain() {
    let base = WingParams::default();
    for n in [1, 3, 5] {
        let mut errs = Vec::new();
        for theta0 in [1e-3, 2e-3] {
            let mut p = base.clone();
            p.geometry.release_angle_rad = theta0;
            let model = Coupled::new(&p, n);
            let chain = model.linearized();
            // off-diagonal mass terms vanish at theta = 0
            for i in 0..n {
                for j in 0..n {
                    if i != j {
                        assert_eq!(chain.mass[(i, j)], 0.0);
                    }
                }
            }
            let resp = chain
                .free_response(&vec![theta0; n], &vec![0.0; n])
                .unwrap();
            let d = simulate(&p, Model::Coupled, n, FREE).unwrap();
            let w0 = (p.potential_coefficient_n_m_per_rad()
                / (p.unit.rod_mass_kg * p.rod_length_m().powi(2)))
            .sqrt();
            let mut worst_t: f64 = 0.0;
            for (i, t) in times(&d).iter().enumerate() {
                let exact = resp.first_zero(i, 1.0).unwrap();
                assert!((exact - PI / (2.0 * w0)).abs() < 1e-12);
                worst_t = worst_t.max(rel(*t, exact));
            }
            // the nonlinear terms are O(theta0^2) relative, with the mass carried by the root
            // unit over a rod's mass as coefficient
            let carried = n as f64 * (p.unit.moving_rib_mass_kg + 6.0 * p.unit.rod_mass_kg)
                / p.unit.rod_mass_kg;
            assert!(
                worst_t < 2.0 * theta0 * theta0 * carried,
                "n={n} theta0={theta0}: {worst_t}"
            );
            let mut worst_x: f64 = 0.0;
            for k in 0..=400 {
                let t = d.end_time_s() * k as f64 / 400.0;
                let x = resp.displacement(t);
                let s = d.sample(t);
                for i in 0..n {
                    worst_x = worst_x.max((s.units[i].theta_rad - x[i]).abs());
                }
            }
            // phase error of that size accumulated over ~3.5 quarter periods
            assert!(
                worst_x < 10.0 * theta0.powi(3) * carried,
                "n={n} theta0={theta0}: {worst_x}"
            );
            errs.push(worst_t);
        }
        // doubling the amplitude quadruples the disagreement: it is the O(theta^2)
        // nonlinearity, nothing else
        let ratio = errs[1] / errs[0];
        assert!(ratio > 3.5 && ratio < 4.5, "n={n}: {errs:?}");
    }
}

/// A generic linear chain with a full mass matrix: integration against the modal solution
/// (exercises the coupled mass-matrix path of the solver through the paper chain with a
/// non-default mass).
#[test]
fn paper_chain_with_given_mass_keeps_times() {
    let mut p = WingParams::default();
    p.paper_chain.equivalent_mass_kg = Some(0.5);
    let a = times(&simulate(&p, Model::PaperChain, 4, FREE).unwrap());
    let b = paper_chain_free_times(4, 0.1570).unwrap();
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() < 1e-9);
    }
    let m = LinearChain::paper(4, 0.5, 1.0);
    assert_eq!(m.dof(), 4);
}

#[test]
fn locking_on_both_sides_of_the_snap_fit_threshold() {
    for model in [Model::Nonlinear, Model::Coupled] {
        let p = WingParams::default();
        let e = simulate(&p, model, 1, LOCK).unwrap().units[0]
            .lock_kinetic_energy_j
            .unwrap();
        for (factor, want) in [
            (1.0 - 1e-6, LockState::Locked),
            (1.0, LockState::Locked),
            (1.0 + 1e-6, LockState::LockFailed),
        ] {
            let mut q = p.clone();
            q.lock.energy_absorption_j = e * factor;
            let d = simulate(&q, model, 1, LOCK).unwrap();
            assert_eq!(d.units[0].lock_state, want, "{model} factor {factor}");
            let t = d.units[0].lock_time_s.unwrap();
            let phase = d.sample(t).phase;
            let want_phase = if want == LockState::Locked {
                WingPhase::DeployedLocked
            } else {
                WingPhase::Fault
            };
            assert_eq!(phase, want_phase);
        }
    }
    // five coupled units: a threshold between the two smallest lock energies fails exactly the
    // units below it, and the wing is in Fault from the first failure on
    let p = WingParams::default();
    let d = simulate(&p, Model::Coupled, 5, LOCK).unwrap();
    let mut es: Vec<f64> = d
        .units
        .iter()
        .map(|u| u.lock_kinetic_energy_j.unwrap())
        .collect();
    assert!(
        es.iter().all(|&e| e >= p.lock.energy_absorption_j),
        "default locks every unit: {es:?}"
    );
    assert!(d.units.iter().all(|u| u.lock_state == LockState::Locked));
    es.sort_by(f64::total_cmp);
    let mut q = p.clone();
    q.lock.energy_absorption_j = 0.5 * (es[0] + es[1]);
    let d2 = simulate(&q, Model::Coupled, 5, LOCK).unwrap();
    let failed: Vec<usize> = d2
        .units
        .iter()
        .filter(|u| u.lock_state == LockState::LockFailed)
        .map(|u| u.index)
        .collect();
    assert_eq!(failed.len(), 1, "{:?}", d2.units);
    let tf = d2.units[failed[0] - 1].lock_time_s.unwrap();
    assert_eq!(d2.sample(tf - 1e-9).phase, WingPhase::Deploying);
    assert_eq!(d2.sample(tf).phase, WingPhase::Fault);
    assert_eq!(d2.sample(10.0).phase, WingPhase::Fault);
    // the lock only changes the state label: times are the same
    for (a, b) in d.units.iter().zip(&d2.units) {
        assert_eq!(a.lock_time_s, b.lock_time_s);
    }
}

#[test]
fn default_five_unit_wing_locks_every_unit_in_the_physical_models() {
    let p = WingParams::default();
    for model in [Model::Nonlinear, Model::Coupled] {
        let d = simulate(&p, model, 5, LOCK).unwrap();
        assert!(
            d.units.iter().all(|u| u.lock_state == LockState::Locked),
            "{model}: {:?}",
            d.units
        );
        let t = d.fully_deployed_time_s.unwrap();
        assert_eq!(d.sample(t).phase, WingPhase::DeployedLocked);
        assert_eq!(d.sample(t - 1e-9).phase, WingPhase::Deploying);
    }
}

/// Lock times are located to far better than 1e-6 s: against a run at 1000x tighter
/// tolerance, and the state at the lock time is exactly 0 afterwards.
#[test]
fn lock_event_location_precision() {
    let p = WingParams::default();
    let mut tight = p.clone();
    tight.simulation.rtol = 1e-13;
    tight.simulation.atol = 1e-15;
    for model in Model::ALL {
        let a = simulate(&p, model, 5, LOCK).unwrap();
        let b = simulate(&tight, model, 5, LOCK).unwrap();
        for (ua, ub) in a.units.iter().zip(&b.units) {
            let (ta, tb) = (ua.lock_time_s.unwrap(), ub.lock_time_s.unwrap());
            assert!(
                (ta - tb).abs() < 1e-8,
                "{model} unit {}: {ta} vs {tb}",
                ua.index
            );
            let i = ua.index - 1;
            let before = a.sample(ta - 1e-9);
            let at = a.sample(ta);
            assert_eq!(before.units[i].lock_state, LockState::Unlocked);
            assert_ne!(at.units[i].lock_state, LockState::Unlocked);
            assert_eq!(at.units[i].theta_rad, 0.0);
            assert_eq!(at.units[i].theta_rate_rad_s, 0.0);
            assert_eq!(a.sample(ta + 0.01).units[i].theta_rad, 0.0);
            assert!(before.units[i].theta_rad > 0.0);
            assert!(
                before.units[i].theta_rad < 1e-6,
                "{}",
                before.units[i].theta_rad
            );
        }
    }
}

#[test]
fn fold_stop_keeps_units_from_folding_past_90_degrees() {
    let p = WingParams::default();
    let d = simulate(&p, Model::Coupled, 5, LOCK).unwrap();
    let mut max_theta: f64 = 0.0;
    for k in 0..=5000 {
        let s = d.sample(d.end_time_s() * k as f64 / 5000.0);
        for u in &s.units {
            max_theta = max_theta.max(u.theta_rad);
            assert!(u.rib_spacing_m >= p.geometry.rib_spacing_folded_m - 1e-12);
        }
    }
    assert!(max_theta <= FRAC_PI_2 + 1e-12, "{max_theta}");
    // the inboard units start held against the stop by the tip unit's reaction ...
    let held0: Vec<usize> = d
        .events
        .iter()
        .filter(|e| e.t_s == 0.0 && e.kind == EventKind::FoldStopHold)
        .map(|e| e.unit)
        .collect();
    assert_eq!(held0, vec![1, 2, 3, 4]);
    // ... and without the stop the coupled model would fold them past 90 deg
    let mut q = p.clone();
    q.simulation.fold_stop = false;
    let d2 = simulate(&q, Model::Coupled, 5, LOCK).unwrap();
    let over = (0..=2000)
        .map(|k| d2.sample(d2.end_time_s() * k as f64 / 2000.0))
        .flat_map(|s| s.units.into_iter().map(|u| u.theta_rad))
        .fold(0.0_f64, f64::max);
    assert!(over > FRAC_PI_2 + 0.01, "{over}");
}

#[test]
fn span_and_phases_from_samples() {
    let p = WingParams::default();
    let d = simulate(&p, Model::Coupled, 5, LOCK).unwrap();
    let s = d.sample(-0.1);
    assert_eq!(s.phase, WingPhase::Stowed);
    assert!((s.extension_fraction).abs() < 1e-12);
    assert!((s.semi_span_m - 0.61).abs() < 1e-12);
    assert!((s.span_ratio - 1.0).abs() < 1e-12);
    assert_eq!(d.sample(0.0).phase, WingPhase::Deploying);
    let t = d.fully_deployed_time_s.unwrap();
    let s = d.sample(t + 1.0);
    assert_eq!(s.phase, WingPhase::DeployedLocked);
    assert!((s.semi_span_m - 1.0).abs() < 1e-12);
    assert!((s.extension_fraction - 1.0).abs() < 1e-12);
    assert!((s.span_ratio - 1.0 / 0.61).abs() < 1e-12);
    assert!((2.0 * s.semi_span_m - d.span.span_deployed_m()).abs() < 1e-12);
    // monotone extension while deploying (coupled units never fold back past the stop)
    let mid = d.sample(0.5 * t);
    assert!(mid.extension_fraction > 0.0 && mid.extension_fraction < 1.0);
    let seg: f64 = mid.units.iter().map(|u| u.rib_spacing_m).sum();
    assert!((seg - mid.morphing_segment_length_m).abs() < 1e-15);
    // paper-chain maps x linearly onto theta: x = -stroke -> 90 deg
    let c = simulate(&p, Model::PaperChain, 2, LOCK).unwrap();
    let s0 = c.sample(0.0);
    assert!((s0.units[0].theta_rad - FRAC_PI_2).abs() < 1e-15);
    assert!((s0.units[0].displacement_m.unwrap() + 0.078).abs() < 1e-15);
}

#[test]
fn sampling_is_cheap() {
    let p = WingParams::default();
    let d = simulate(&p, Model::Coupled, 5, LOCK).unwrap();
    let mut snap = d.sample(0.0);
    let n = 20_000;
    let start = std::time::Instant::now();
    let mut acc = 0.0;
    for k in 0..n {
        d.sample_into(k as f64 * 3e-5, &mut snap);
        acc += snap.semi_span_m;
    }
    let per = start.elapsed().as_secs_f64() / n as f64;
    assert!(acc > 0.0);
    // 500 Hz needs 2 ms per sample; even a debug build is orders of magnitude below that
    assert!(per < 1e-4, "{per} s per sample");
}

#[test]
fn rejects_bad_requests() {
    let p = WingParams::default();
    let e = simulate(&p, Model::Coupled, 0, LOCK)
        .unwrap_err()
        .to_string();
    assert!(e.contains("units"), "{e}");
    let mut q = p.clone();
    q.unit.rod_mass_kg = -1.0;
    let e = simulate(&q, Model::Coupled, 2, LOCK)
        .unwrap_err()
        .to_string();
    assert!(e.contains("unit.rod_mass_kg"), "{e}");
}

/// A run that cannot finish in `max_time_s` reports the units that never reached equilibrium.
#[test]
fn unfinished_run_is_a_fault() {
    let mut p = WingParams::default();
    p.simulation.max_time_s = 0.2;
    let d = simulate(&p, Model::Coupled, 5, LOCK).unwrap();
    assert!(d.fully_deployed_time_s.is_none());
    assert_eq!(d.units[4].lock_state, LockState::Locked);
    assert!(d.units[0].lock_time_s.is_none());
    assert_eq!(d.units[0].lock_state, LockState::Unlocked);
    assert_eq!(d.sample(0.1).phase, WingPhase::Deploying);
    assert_eq!(d.sample(0.3).phase, WingPhase::Fault);
}
