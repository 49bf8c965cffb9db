//! Nothing lost, nothing crashes: long runs are refused or grow their recording instead of
//! aborting the process, writers replace files atomically, contacts must start closed,
//! and the smaller typed errors of loading and running.

mod support;

use bracing::Error;
use bracing::sim::{MAX_RECORDING_BYTES, RESERVE_CHUNK_ROWS, Scenario, sweep};
use std::time::Instant;

#[test]
fn a_recording_too_large_is_refused_before_the_run() {
    let mut sc = Scenario::paper();
    sc.simulation.duration = 1e6;
    let start = Instant::now();
    let e = sc.run().map(|_| ()).unwrap_err();
    let elapsed = start.elapsed().as_secs_f64();
    eprintln!("{e} (after {elapsed:.3} s)");
    match &e {
        Error::OutOfMemory { what, bytes, .. } => {
            assert!(what.contains("200000001 samples"), "{what}");
            assert!(*bytes > MAX_RECORDING_BYTES, "{bytes}");
        }
        other => panic!("expected OutOfMemory, got {other:?}"),
    }
    assert!(e.to_string().contains(" GB "), "{e}");
    assert!(elapsed < 1.0, "refused after {elapsed} s");
}

#[test]
fn a_sweep_with_a_run_too_large_returns_the_others() {
    let mut long = Scenario::paper();
    long.simulation.duration = 1e6;
    let mut short = Scenario::paper();
    short.simulation.duration = 0.5;
    let results = sweep(&[short.clone(), long, short], Some(2), &|_, _| {}).unwrap();
    assert!(matches!(results[1], Err(Error::OutOfMemory { .. })));
    for r in [&results[0], &results[2]] {
        assert_eq!(r.as_ref().unwrap().rows, 101);
    }
}

#[test]
fn a_run_longer_than_the_reserved_chunk_grows_its_recording() {
    let mut sc = Scenario::paper();
    sc.simulation.dt = 1e-3;
    sc.simulation.duration = (2.5 * RESERVE_CHUNK_ROWS as f64).round() * 1e-3;
    let r = sc.run().unwrap();
    assert_eq!(r.rows, sc.simulation.steps() + 1);
    assert!(r.rows > 2 * RESERVE_CHUNK_ROWS);
    r.check().unwrap();
    let t = &r.series.t;
    assert!((t[r.rows - 1] - sc.simulation.duration).abs() < 1e-9);
}

// ---- writers ---------------------------------------------------------------------------------

#[test]
fn to_csv_of_a_result_edited_by_hand_is_an_error_not_a_panic() {
    let mut sc = Scenario::paper();
    sc.simulation.duration = 0.05;
    let good = sc.run().unwrap();
    let dir = support::temp_dir("edited-result");
    let path = dir.join("run.csv");
    good.to_csv(&path).unwrap();
    let before = std::fs::read_to_string(&path).unwrap();
    let mut edited = [good.clone(), good.clone(), good.clone()];
    edited[0].rows += 5;
    edited[1].info.points.push("extra".into());
    edited[2].series.q.truncate(3);
    for r in &edited {
        for e in [
            r.to_csv(&path).unwrap_err(),
            r.to_json(dir.join("run.json")).unwrap_err(),
        ] {
            assert!(matches!(e, Error::InvalidResult { .. }), "{e:?}");
            eprintln!("{e}");
        }
    }
    assert_eq!(std::fs::read_to_string(&path).unwrap(), before);
    assert!(!dir.join("run.json").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn writers_name_a_parent_that_is_not_a_directory() {
    let dir = support::temp_dir("not-a-dir");
    let file = dir.join("plain");
    std::fs::write(&file, "x").unwrap();
    let mut sc = Scenario::paper();
    sc.simulation.duration = 0.01;
    let r = sc.run().unwrap();
    let errors = [
        r.to_csv(file.join("run.csv")).unwrap_err(),
        r.to_json(file.join("a/run.json")).unwrap_err(),
        sc.save(file.join("sc.toml")).unwrap_err(),
        bracing::Model::paper_arm()
            .save(file.join("m.toml"))
            .unwrap_err(),
    ];
    for e in errors {
        assert!(
            matches!(&e, Error::NotADirectory { path, .. } if *path == file),
            "{e:?}"
        );
        assert!(e.to_string().ends_with("plain is not a directory"), "{e}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

// ---- contacts must start closed --------------------------------------------------------------

#[test]
fn a_contact_that_starts_off_its_surface_is_refused() {
    use bracing::contact::SurfaceSpec;
    let mut sc = Scenario::paper();
    sc.simulation.duration = 0.1;
    let SurfaceSpec::Plane(plane) = &mut sc.contacts[0].surface else {
        panic!("the paper's contact is a plane")
    };
    plane.offset = 0.3;
    let e = sc.run().map(|_| ()).unwrap_err();
    eprintln!("{e}");
    match &e {
        Error::ContactNotClosed {
            contact, gap, rate, ..
        } => {
            assert_eq!(contact, "elbow_on_table");
            assert!(
                (gap + 0.3).abs() < 1e-12 && rate.abs() < 1e-12,
                "{gap} {rate}"
            );
        }
        other => panic!("expected ContactNotClosed, got {other:?}"),
    }
    assert!(e.to_string().contains("C(q0) = -0.3"), "{e}");
    // Moving off the surface at the start is refused too.
    let mut sc = Scenario::paper();
    sc.simulation.duration = 0.1;
    sc.initial.qd = vec![0.1, 0.0, 0.0, 0.0];
    let e = sc.run().map(|_| ()).unwrap_err();
    assert!(
        matches!(&e, Error::ContactNotClosed { gap, rate, .. } if gap.abs() < 1e-12 && rate.abs() > 1e-3),
        "{e:?}"
    );
    // Within a wider tolerance the run goes on (the contact is then held where it is).
    sc.simulation.initial_rate_tolerance = 1.0;
    sc.run().unwrap();
    sc.simulation.initial_gap_tolerance = f64::NAN;
    let e = sc.run().map(|_| ()).unwrap_err();
    assert!(
        matches!(e, Error::InvalidParameter { ref what, .. } if what == "initial_gap_tolerance")
    );
}

// ---- smaller errors ----------------------------------------------------------------------------

#[test]
fn a_step_longer_than_the_duration_is_an_error() {
    let mut sc = Scenario::paper();
    sc.simulation.duration = 0.002;
    let e = sc.run().map(|_| ()).unwrap_err();
    assert!(
        matches!(&e, Error::InvalidParameter { what, .. } if what == "dt"),
        "{e:?}"
    );
    assert!(e.to_string().contains("longer than the duration"), "{e}");
    // A zero duration is still a run of only the initial sample.
    sc.simulation.duration = 0.0;
    assert_eq!(sc.run().unwrap().rows, 1);
}

#[test]
fn an_unknown_model_name_lists_the_built_in_models() {
    let mut sc = Scenario::paper();
    sc.model = bracing::sim::ModelSource::Name("paperarm".into());
    let e = sc.run().map(|_| ()).unwrap_err();
    eprintln!("{e}");
    assert!(
        matches!(&e, Error::UnknownModel { name, built_in, .. } if name == "paperarm" && built_in == &["paper_arm"]),
        "{e:?}"
    );
    let text = e.to_string();
    assert!(
        text.contains("no built-in model or model file \"paperarm\""),
        "{text}"
    );
    assert!(!text.contains("unsupported file format"), "{text}");
    // A missing file with a model extension is still the I/O error of that file.
    sc.model = bracing::sim::ModelSource::Name("missing.toml".into());
    let e = sc.run().map(|_| ()).unwrap_err();
    assert!(matches!(e, Error::Io { .. }), "{e:?}");
}
