//! The repository stands alone: no text file refers to a path outside it.
//!
//! Every tracked (or new, not ignored) text file is read; the test fails on a mention of the
//! notes folder the paper summary came from, on an absolute path of the machine it was written
//! on, and on any relative path whose `..` segments climb above the repository root from the
//! file's folder (two `..` from `src/model/` reach the root and are fine, one from the root is
//! not). The paper notes the project relies on are `docs/paper.md`.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The forbidden strings, built at run time so that this file does not match itself.
fn forbidden() -> Vec<String> {
    vec![
        format!("{}/{}", "..", "shared"),
        format!("{}/{}/", "shared", "paper"),
        format!("/{}/", "work"),
    ]
}

/// Repository files, relative to the root: `git ls-files` (tracked and new, not ignored), or,
/// without git, a walk of the tree that skips hidden folders, `target` and `out`.
fn repository_files(root: &Path) -> Vec<PathBuf> {
    let git = Command::new("git")
        .args([
            "ls-files",
            "-z",
            "--cached",
            "--others",
            "--exclude-standard",
        ])
        .current_dir(root)
        .output();
    if let Ok(out) = git
        && out.status.success()
    {
        return out
            .stdout
            .split(|&b| b == 0)
            .filter(|p| !p.is_empty())
            .map(|p| PathBuf::from(String::from_utf8_lossy(p).into_owned()))
            .filter(|p| root.join(p).is_file())
            .collect();
    }
    let mut files = Vec::new();
    let mut stack = vec![PathBuf::new()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(root.join(&dir)).unwrap() {
            let entry = entry.unwrap();
            let name = entry.file_name().to_string_lossy().into_owned();
            let rel = dir.join(&name);
            let kind = entry.file_type().unwrap();
            if kind.is_dir() {
                if !(name.starts_with('.') || name == "target" || name == "out") {
                    stack.push(rel);
                }
            } else if kind.is_file() {
                files.push(rel);
            }
        }
    }
    files
}

fn is_path_char(c: u8) -> bool {
    c.is_ascii_alphanumeric() || matches!(c, b'_' | b'-' | b'.' | b'$' | b'{' | b'}')
}

/// The longest chains of `..` path segments in `line` (as in `include_str!`, `cd "$here/…"` or
/// a Markdown link; see the test below): the number of segments of each chain. A `..` counts only next to a `/`, so Rust ranges
/// (`0..n`, `[..]`) and ellipses are not paths.
fn parent_chains(line: &str) -> Vec<usize> {
    let b = line.as_bytes();
    let mut chains = Vec::new();
    let mut i = 0;
    while i + 1 < b.len() {
        let is_segment = |k: usize| {
            k + 1 < b.len()
                && b[k] == b'.'
                && b[k + 1] == b'.'
                && (k == 0 || b[k - 1] == b'/' || !is_path_char(b[k - 1]))
                && (k + 2 == b.len() || b[k + 2] == b'/' || !is_path_char(b[k + 2]))
        };
        if !is_segment(i) {
            i += 1;
            continue;
        }
        let mut n = 0;
        let mut k = i;
        let mut slash = i > 0 && b[i - 1] == b'/';
        while is_segment(k) {
            n += 1;
            if k + 2 < b.len() && b[k + 2] == b'/' {
                slash = true;
                k += 3;
            } else {
                k += 2;
                break;
            }
        }
        if slash {
            chains.push(n);
        }
        i = k.max(i + 2);
    }
    chains
}

#[test]
fn parent_chains_finds_paths_only() {
    let up = "..";
    assert_eq!(
        parent_chains(&format!("include_str!(\"{up}/{up}/m.toml\")")),
        [2]
    );
    assert_eq!(
        parent_chains(&format!("root=$(cd \"$here/{up}/{up}\" && pwd)")),
        [2]
    );
    assert_eq!(
        parent_chains(&format!("see ({up}/src) and a/{up}/b")),
        [1, 1]
    );
    assert_eq!(parent_chains(&format!("[paper]({up}/docs/paper.md)")), [1]);
    assert!(parent_chains("for i in 0..n { x[..]; y[1..] } … and so on...").is_empty());
}

#[test]
fn no_file_refers_outside_the_repository() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let files = repository_files(root);
    assert!(
        files.iter().any(|f| f == Path::new("README.md")),
        "README.md not among the repository files"
    );
    let forbidden = forbidden();
    let mut bad = Vec::new();
    for file in &files {
        let Ok(bytes) = std::fs::read(root.join(file)) else {
            continue;
        };
        // Text files only (figures and other binaries are not UTF-8 or contain NUL).
        let Ok(text) = String::from_utf8(bytes) else {
            continue;
        };
        if text.contains('\0') {
            continue;
        }
        let depth = file.components().count() - 1;
        for (n, line) in text.lines().enumerate() {
            let place = format!("{}:{}: {}", file.display(), n + 1, line.trim());
            if forbidden.iter().any(|f| line.contains(f.as_str())) {
                bad.push(place);
            } else if parent_chains(line).into_iter().any(|ups| ups > depth) {
                bad.push(format!("{place}   (climbs above the repository root)"));
            }
        }
    }
    assert!(
        bad.is_empty(),
        "references to paths outside the repository (the paper notes are docs/paper.md):\n{}",
        bad.join("\n")
    );
}
