//! sera's controller on its 42 sensors, where no search finds a way to the goal because
//! what the sensors saw of a parked arm_1 covers it: an echo's uncertainty is the cone's
//! width at its range, so a point seen from afar can swallow a target that arm_1 truly
//! leaves 10 cm clear. Before the controller approached (straight toward the goal as far as
//! its plan margin allows, looking again from nearer) both of these tuning-seed episodes
//! timed out with arm_2 standing still, searching and finding no way, for the last 10–15 s
//! (seed 31 never reached its first target).
//!
//! And where a hold is broken by backing off and there is nowhere with more room to back off
//! to: the controller used to widen its plan margin by 3 cm for two seconds anyway, which
//! closed the narrow way it had; now it plans with only the governor's margin for those two
//! seconds. Before, both episodes of the second test timed out standing still.

mod common;

/// The episode succeeds, and never stays in one state for 5 s or more.
fn reached_without_a_long_hold(mode: &str, behaviour: &str, seed: u64) {
    let seed_arg = seed.to_string();
    let args = [
        "--sera-graph",
        "assets/demo/graph-6d",
        "--mode",
        mode,
        "--behaviour",
        behaviour,
        "--seed",
        &seed_arg,
        "--episodes",
        "1",
    ];
    let tag = format!("blocked-goal-{mode}-{behaviour}-{seed}");
    let ep = common::episodes(&tag, &args, &[seed]).remove(0);
    let r = &ep["result"];
    let states: Vec<(f64, &str)> = r["states"]
        .as_array()
        .expect("the state machine's transitions")
        .iter()
        .filter_map(|s| Some((s[0].as_f64()?, s[1].as_str()?)))
        .collect();
    assert_eq!(
        r["outcome"], "success",
        "{mode} {behaviour} seed {seed}: {} after {} targets (states {states:?})",
        r["outcome"], r["targets_reached"]
    );
    // The longest time in one state (the last one until the episode ends).
    let end = r["execution_s"].as_f64().expect("the execution time");
    let mut times: Vec<f64> = states.iter().map(|s| s.0).collect();
    times.push(end);
    let longest = times.windows(2).map(|w| w[1] - w[0]).fold(0.0f64, f64::max);
    assert!(
        longest < 5.0,
        "{mode} {behaviour} seed {seed}: {longest:.1} s in one state ({states:?})"
    );
}

#[test]
fn a_goal_covered_by_a_far_echo_is_reached_by_looking_from_nearer() {
    for (behaviour, seed) in [("random", 31), ("scripted", 83)] {
        reached_without_a_long_hold("b", behaviour, seed);
    }
}

#[test]
fn a_hold_with_nowhere_to_back_off_to_is_left_on_the_governor_margin() {
    for (mode, seed) in [("a", 353), ("b", 318)] {
        reached_without_a_long_hold(mode, "random", seed);
    }
}
