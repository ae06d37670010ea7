//! The dedicated solver against Clarabel on the same program (the first 2,000 instances
//! of the family of `tests/common/crosscheck.rs`; the 10⁵-instance run is the harness
//! `examples/crosscheck.rs`, see `docs/sdp-coarse.md`). Clarabel is the independent
//! reference: the two share only the program's data (checked entry for entry by a unit
//! test), not a line of solver code.

mod common;

use common::crosscheck::case;
use cv2x_sdp_coarse::{Formulation, Penalty, SdpConfig, SdpEstimator, TieBreak};

/// Both at a tolerance where Clarabel's own values are accurate to ~1e-9 (at 1e-8, with
/// its iterative refinement off for ℓ∞, they are off by up to 4e-7).
const TOLERANCE: f64 = 1e-10;

fn pair(penalty: Penalty, tie_break: TieBreak) -> (SdpEstimator, SdpEstimator) {
    let config = SdpConfig { tolerance: TOLERANCE, tie_break, ..SdpConfig::with_penalty(penalty) };
    (
        SdpEstimator::new(config).unwrap(),
        SdpEstimator::new(SdpConfig { formulation: Formulation::SecondOrderCone, ..config }).unwrap(),
    )
}

#[test]
fn the_dedicated_solver_agrees_with_clarabel_on_two_thousand_instances() {
    let (dedicated, clarabel) = pair(Penalty::LInf, TieBreak::MaxGap);
    let mut far_without_tie_break = 0;
    let (raw_d, raw_c) = pair(Penalty::LInf, TieBreak::SolverPoint);
    for k in 0..2000 {
        let c = case(2, k);
        let (a, b) = (dedicated.solve(&c.epoch), clarabel.solve(&c.epoch));
        let (a, b) = match (a, b) {
            (Ok(a), Ok(b)) => (a, b),
            (a, b) => panic!("instance {k} ({:?}): inconsistent outcomes {a:?} / {b:?}", c.kind),
        };
        let rel = (a.lower_bound - b.lower_bound).abs() / b.lower_bound;
        assert!(rel <= 1e-7, "instance {k}: f(μ̂) {} vs {}", a.lower_bound, b.lower_bound);
        let d = nalgebra::distance(&a.position, &b.position);
        assert!(d <= 1e-2, "instance {k} ({:?}, N = {}): fixes {d} m apart", c.kind, c.n);
        if k < 400 {
            let (x, y) = (raw_d.solve(&c.epoch).unwrap(), raw_c.solve(&c.epoch).unwrap());
            if nalgebra::distance(&x.position, &y.position) > 0.1 {
                far_without_tie_break += 1;
            }
        }
    }
    // The tie-break is what makes the positions agree: without it the solvers stop at
    // points of flat optimal segments decimetres to metres apart.
    assert!(far_without_tie_break >= 3, "only {far_without_tie_break} flat optima among 400 instances");
}

#[test]
fn the_l2_and_l1_penalties_agree_with_clarabel_too() {
    for penalty in [Penalty::L2, Penalty::L1] {
        let (dedicated, clarabel) = pair(penalty, TieBreak::MaxGap);
        for k in 0..150 {
            let c = case(3, k);
            let (a, b) = (dedicated.solve(&c.epoch).unwrap(), clarabel.solve(&c.epoch).unwrap());
            let rel = (a.lower_bound - b.lower_bound).abs() / b.lower_bound;
            assert!(rel <= 1e-7, "{penalty:?} instance {k}: f(μ̂) {} vs {}", a.lower_bound, b.lower_bound);
            // Nearly collinear RSUs leave ℓ1/ℓ2 optima flat across the line (decimetres
            // apart at this tolerance, the values still equal): positions are compared
            // on the other geometries.
            let d = nalgebra::distance(&a.position, &b.position);
            assert!(
                d <= 5e-2 || c.kind == common::crosscheck::Kind::NearlyCollinear,
                "{penalty:?} instance {k} ({:?}): fixes {d} m apart",
                c.kind
            );
        }
    }
}
