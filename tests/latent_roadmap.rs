//! sera's controller on the paper's 2-D latent roadmap (`assets/demo/graph`), on its 42
//! sensors, against a scripted arm_1 that parks beside arm_2's target. The roadmap nodes
//! nearest the target that reach it straight (the goal's entries) can all lie where the
//! parked arm_1 stands; a search toward them finds no way at all, and before the entries
//! were widened the arm stayed in `planning` for the whole episode (two of these three
//! seeds timed out without a plan).

mod common;

#[test]
fn on_the_latent_roadmap_a_target_beside_a_parked_arm_1_is_reached() {
    let args = [
        "--mode",
        "a",
        "--behaviour",
        "scripted",
        "--seed",
        "1000",
        "--episodes",
        "3",
    ];
    let seeds = [1000, 1001, 1002];
    for (seed, ep) in seeds.iter().zip(common::episodes("latent", &args, &seeds)) {
        let r = &ep["result"];
        let states: Vec<&str> = r["states"]
            .as_array()
            .expect("the state machine's transitions")
            .iter()
            .filter_map(|s| s[1].as_str())
            .collect();
        assert_eq!(
            r["outcome"], "success",
            "seed {seed}: {} (states {states:?})",
            r["outcome"]
        );
        assert!(
            states
                .iter()
                .any(|s| *s == "following" || *s == "detouring"),
            "seed {seed}: never followed a plan ({states:?})"
        );
    }
}
