//! Where the robots of the `example-robot-data` package are installed.
//!
//! The package (`pip install example-robot-data`) carries URDFs of real robots (the Panda,
//! UR5, iiwa, …); bracing reads them from where it is installed and vendors none. An overlay
//! names such a URDF as `${BRACING_ROBOT_DATA}/panda_description/urdf/panda.urdf`
//! (`models/panda.overlay.toml`); [`robot_data_dir`] is what `${BRACING_ROBOT_DATA}` stands for:
//!
//! 1. the environment variable [`ROBOT_DATA_VAR`] when it is set and not empty;
//! 2. else the package's `robots` folder as the Python interpreter reports it through
//!    `importlib.metadata`: the interpreter registered with [`set_python_interpreter`] (the
//!    Python module registers its own `sys.executable` when it is imported), else
//!    `$BRACING_PYTHON`, else `python3` on the `PATH`. The answer is asked once per process.
//!
//! `None` when neither gives an existing folder (the package is not installed).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The environment variable naming example-robot-data's `robots` folder.
pub const ROBOT_DATA_VAR: &str = "BRACING_ROBOT_DATA";

/// The environment variable naming the Python interpreter asked for the folder.
pub const PYTHON_VAR: &str = "BRACING_PYTHON";

/// The folder inside the distribution (its files are installed under a `cmeel.prefix`).
const ROBOTS_IN_DISTRIBUTION: &str = "cmeel.prefix/share/example-robot-data/robots";

static INTERPRETER: OnceLock<PathBuf> = OnceLock::new();
static FROM_PYTHON: OnceLock<Option<PathBuf>> = OnceLock::new();

/// Registers the Python interpreter to ask (the first registration wins; `false` when one was
/// already registered). The Python module calls it with `sys.executable`, so that a script run
/// by a virtual environment's interpreter finds the package installed there.
pub fn set_python_interpreter(path: impl Into<PathBuf>) -> bool {
    INTERPRETER.set(path.into()).is_ok()
}

/// The `robots` folder of the installed example-robot-data (see the [module](self) docs for
/// the order in which it is looked for), or `None`.
pub fn robot_data_dir() -> Option<PathBuf> {
    if let Some(dir) = std::env::var_os(ROBOT_DATA_VAR).filter(|d| !d.is_empty()) {
        return Some(PathBuf::from(dir));
    }
    FROM_PYTHON.get_or_init(ask_python).clone()
}

/// The interpreter [`robot_data_dir`] asks.
fn interpreter() -> PathBuf {
    if let Some(p) = INTERPRETER.get() {
        return p.clone();
    }
    std::env::var_os(PYTHON_VAR)
        .filter(|p| !p.is_empty())
        .map_or_else(|| PathBuf::from("python3"), PathBuf::from)
}

fn ask_python() -> Option<PathBuf> {
    let script = format!(
        "import importlib.metadata as m; \
         print(m.distribution('example-robot-data').locate_file('{ROBOTS_IN_DISTRIBUTION}'))"
    );
    let out = std::process::Command::new(interpreter())
        .args(["-c", &script])
        .stderr(std::process::Stdio::null())
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    let dir = String::from_utf8(out.stdout).ok()?;
    let dir = Path::new(dir.trim());
    dir.is_dir().then(|| dir.to_path_buf())
}

/// A short description of where the folder was looked for, for error messages.
pub(crate) fn looked_for() -> String {
    format!(
        "${ROBOT_DATA_VAR} is not set and {} did not report an installed example-robot-data \
         (pip install example-robot-data)",
        interpreter().display()
    )
}
