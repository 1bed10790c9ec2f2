//! Every committed corpus and regression input of every target runs without a panic, and a
//! short deterministic fuzz of each finds none (the full runs, ten minutes a target, are in
//! the README; they are not part of the test suite). One test: the fuzzer's panic hook is
//! the process's.

#[test]
fn seeds_regressions_and_a_short_fuzz_of_every_target_run_without_a_panic() {
    for t in sera_fuzz::TARGETS {
        assert!(
            !sera_fuzz::seeds(t).is_empty(),
            "{}: no corpus (run `sera-fuzz seed`)",
            t.name
        );
        let bad = sera_fuzz::replay(t);
        assert!(bad.is_empty(), "{}: {bad:?}", t.name);
    }
    for t in sera_fuzz::TARGETS {
        let r = sera_fuzz::fuzz(t, 60.0, 150, 7);
        assert_eq!(r.execs, 150, "{}", t.name);
        assert!(r.crashes.is_empty(), "{}: {:?}", t.name, r.crashes);
    }
}

/// The harness sees a panic (and names it): a target that panics on a byte is caught.
#[test]
fn a_panicking_target_is_caught_with_its_message() {
    fn fragile(data: &[u8], _: &std::path::Path) {
        assert!(!data.contains(&b'!'), "a bang in the input");
    }
    let t = sera_fuzz::Target {
        name: "fragile",
        what: "panics on '!'",
        run: fragile,
    };
    let dir = std::env::temp_dir();
    assert!(sera_fuzz::run_one(&t, b"calm", &dir).is_ok());
    let e = sera_fuzz::run_one(&t, b"loud!", &dir).unwrap_err();
    assert!(e.contains("a bang in the input"), "{e}");
}
