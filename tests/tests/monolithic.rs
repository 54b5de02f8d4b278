//! The coupling engine against the monolithic reference: every implicit scheme
//! with every acceleration converges to the coupled system solved directly;
//! the explicit scheme's error is of its predictor's order in Δt (first for
//! `constant`, second for `linear`); on a stiff case plain
//! Gauss–Seidel fails while Aitken and IQN-ILS converge; the non-convergence
//! policies do what they say. (Scenarios: quickstart-rough.toml,
//! cao-guanying-south.toml, stiff-coupling.toml.)

use orchestrator::monolithic::run_monolithic;
use orchestrator::run::{self, RunOutcome};
use orchestrator::scenario::Scenario;
use orchestrator::transport::{ShmOptions, TransportKind};
use vbi_tests::{deflections, max_abs_diff, shipped};

fn partitioned(s: &Scenario) -> RunOutcome {
    run::run(s, TransportKind::Inproc, &ShmOptions::default()).unwrap()
}

const ACCELERATIONS: [&str; 4] = [
    "{ kind = \"none\" }",
    "{ kind = \"constant\", relaxation = 0.7 }",
    "{ kind = \"aitken\", initial_relaxation = 0.5 }",
    "{ kind = \"iqn-ils\", initial_relaxation = 0.5, reuse_steps = 8 }",
];

#[test]
fn implicit_schemes_converge_to_the_monolithic_solution() {
    for name in ["quickstart-rough.toml", "cao-guanying-south.toml"] {
        let base = shipped(name, &[]);
        let mono = run_monolithic(&base).unwrap();
        let wm = deflections(&mono);
        let peak = wm.iter().cloned().fold(0.0, f64::max);
        for scheme in ["implicit", "parallel-implicit"] {
            for acc in ACCELERATIONS {
                let sch = format!("coupling.scheme=\"{scheme}\"");
                let ac = format!("coupling.acceleration={acc}");
                let s = shipped(
                    name,
                    &[
                        "coupling.tolerance=1e-12",
                        "coupling.max_iterations=500",
                        &sch,
                        &ac,
                    ],
                );
                let o = partitioned(&s);
                assert!(
                    o.failure.is_none(),
                    "{name} {scheme} {acc}: {:?}",
                    o.failure
                );
                let d = max_abs_diff(&deflections(&o), &wm) / peak;
                println!(
                    "{name:<26} {scheme:<18} {:<8} {:>6.2} it/step (max {:>3})  max |w − w_mono| / peak = {d:.2e}",
                    o.coupling.acceleration, o.coupling.iterations_mean, o.coupling.iterations_max
                );
                assert!(d <= 1e-8, "{name} {scheme} {acc}: {d:e}");
            }
        }
    }
}

/// The explicit scheme's lag error against the coupled system solved
/// directly: first order in Δt with the `constant` predictor (the previous
/// step's deck), second order with the default `linear` extrapolation.
#[test]
fn explicit_error_against_monolithic_is_of_the_predictors_order() {
    for (predictor, expected, order) in [("constant", 1.7..2.4, 1), ("linear", 3.3..4.8, 2)] {
        let mut errors = Vec::new();
        let p = format!("coupling.predictor=\"{predictor}\"");
        for dt in ["0.001", "0.0005", "0.00025"] {
            let step = format!("run.time_step={dt}");
            let mono = run_monolithic(&shipped("quickstart.toml", &[&step])).unwrap();
            let exp = partitioned(&shipped(
                "quickstart.toml",
                &[&step, "coupling.scheme=\"explicit\"", &p],
            ));
            let wm = deflections(&mono);
            let peak = wm.iter().cloned().fold(0.0, f64::max);
            let e = max_abs_diff(&deflections(&exp), &wm) / peak;
            println!(
                "explicit, {predictor} predictor, Δt = {dt} s: max |w − w_mono| / peak = {e:.3e}"
            );
            errors.push(e);
        }
        for w in errors.windows(2) {
            let ratio = w[0] / w[1];
            assert!(
                expected.contains(&ratio),
                "{predictor} predictor: halving Δt should divide the error by 2^{order}: ratio {ratio}"
            );
        }
    }
}

#[test]
fn stiff_case_needs_acceleration() {
    let mean = |acc: &str| -> Option<f64> {
        let ac = format!("coupling.acceleration={acc}");
        let o = partitioned(&shipped(
            "stiff-coupling.toml",
            &[&ac, "coupling.max_iterations=100"],
        ));
        println!(
            "stiff case, {acc}: {:?} it/step, failure: {}",
            o.coupling.iterations_mean,
            o.failure.as_ref().map_or("none".into(), |f| f
                .to_string()
                .chars()
                .take(80)
                .collect::<String>())
        );
        o.failure.is_none().then_some(o.coupling.iterations_mean)
    };
    let plain = mean("{ kind = \"none\" }");
    let aitken = mean("{ kind = \"aitken\", initial_relaxation = 0.1 }").expect("Aitken converges");
    let iqn = mean("{ kind = \"iqn-ils\", initial_relaxation = 0.1 }").expect("IQN-ILS converges");
    assert!(
        plain.is_none_or(|p| p > 5.0 * aitken.max(iqn)),
        "plain Gauss–Seidel should fail or be far slower: {plain:?}"
    );
    assert!(
        aitken <= 10.0 && iqn <= 10.0,
        "aitken {aitken}, iqn-ils {iqn}"
    );
    // And they are right: same answer as the monolithic solve.
    let mono = run_monolithic(&shipped("stiff-coupling.toml", &[])).unwrap();
    let o = partitioned(&shipped(
        "stiff-coupling.toml",
        &["coupling.tolerance=1e-12"],
    ));
    let wm = deflections(&mono);
    let peak = wm.iter().cloned().fold(0.0, f64::max);
    assert!(max_abs_diff(&deflections(&o), &wm) / peak <= 1e-8);
}

#[test]
fn nonconvergence_policies() {
    // fail (default): error names the step.
    let o = partitioned(&shipped(
        "stiff-coupling.toml",
        &[
            "coupling.acceleration={ kind = \"none\" }",
            "coupling.max_iterations=5",
        ],
    ));
    let msg = o.failure.expect("must fail").to_string();
    assert!(msg.contains("did not converge at step 1"), "{msg}");
    // accept-with-warning: runs to the end, counts the steps.
    let o = partitioned(&shipped(
        "stiff-coupling.toml",
        &[
            "coupling.acceleration={ kind = \"none\" }",
            "coupling.max_iterations=5",
            "coupling.on_nonconvergence=\"accept-with-warning\"",
        ],
    ));
    assert!(o.failure.is_none());
    assert!(o.coupling.unconverged_steps > 0);
    assert_eq!(o.history.records.len() as u64, 201);
    // retry-smaller-step: the quickstart needs 3 iterations per 1 ms step at
    // 1e-12; with at most 3, windows that need more are halved and finish.
    let o = partitioned(&shipped(
        "quickstart.toml",
        &[
            "coupling.tolerance=1e-12",
            "coupling.max_iterations=3",
            "coupling.on_nonconvergence=\"retry-smaller-step\"",
        ],
    ));
    assert!(o.failure.is_none(), "{:?}", o.failure);
    assert!(o.coupling.step_retries > 0, "no window was halved");
    println!(
        "retry-smaller-step: {} halvings over {} steps",
        o.coupling.step_retries,
        o.history.records.len() - 1
    );
}
