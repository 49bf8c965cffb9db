//! Replays the fuzz inputs on stable through the same entries the fuzz targets call
//! ([`bracing::fuzz`]): the seeds (the repository's own models, scenarios and a result of the
//! paper example) must load and check, and every input of the minimized corpus and every
//! saved crash reproducer must give `Ok` or a typed error, never a panic.

use std::path::{Path, PathBuf};

type Entry = fn(&[u8]) -> bracing::Result<()>;

const TARGETS: [(&str, Entry); 5] = [
    ("model_toml", bracing::fuzz::model_toml),
    ("model_json", bracing::fuzz::model_json),
    ("scenario_toml", bracing::fuzz::scenario_toml),
    ("scenario_json", bracing::fuzz::scenario_json),
    ("result_json", bracing::fuzz::result_json),
];

/// The regular files under `fuzz/<kind>/<target>`, sorted (none if the folder does not exist).
fn inputs(kind: &str, target: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz")
        .join(kind)
        .join(target);
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Vec::new();
    };
    let mut files: Vec<PathBuf> = entries
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    files
}

#[test]
fn seeds_load_and_check() {
    for (target, entry) in TARGETS {
        let seeds = inputs("seeds", target);
        assert!(!seeds.is_empty(), "no seeds for {target}");
        for path in seeds {
            let bytes = std::fs::read(&path).unwrap();
            if let Err(e) = entry(&bytes) {
                panic!("{target}: seed {} fails: {e}", path.display());
            }
        }
    }
}

#[test]
fn corpus_and_artifacts_give_ok_or_a_typed_error() {
    let mut replayed = 0;
    for (target, entry) in TARGETS {
        for kind in ["corpus", "artifacts"] {
            for path in inputs(kind, target) {
                let bytes = std::fs::read(&path).unwrap();
                // A panic fails the test and names the input (cargo prints it).
                eprintln!("{target}: {}", path.display());
                let _typed: bracing::Result<()> = entry(&bytes);
                replayed += 1;
            }
        }
    }
    assert!(replayed > 0, "the fuzz corpus is empty");
}
