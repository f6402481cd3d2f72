//! Scene files: a serde model of a scene, read from and written to RON, and
//! built into a [`ParticleSystem`].
//!
//! ```
//! use phasespace::scene;
//!
//! let src = r#"Scene(
//!     duration: 1.0,
//!     integrator: (name: "rk4", dt: 0.01),
//!     elements: [
//!         Particle(mass: 1.0, x: (0.0, 0.0, 0.0)),
//!         Particle(mass: -1.0, x: (1.0, 0.0, 0.0)),
//!     ],
//! )"#;
//! let err = scene::from_str(src, "bad.ron").unwrap_err();
//! assert_eq!((err.line(), err.column()), (6, 24));
//! assert!(err.to_string().starts_with("bad.ron:6:24: invalid mass -1"));
//! ```
//!
//! Why RON: a scene is a list of *different kinds* of elements, each with
//! nested values (vectors, friction models), and RON writes Rust enums and
//! structs as they read in code — `Spring(a: 0, b: 1, ks: 100.0, kd: 0.5)`,
//! `Plane(…, friction: Coulomb(mu_s: 0.6, mu_k: 0.4))` — one element per
//! line, where TOML needs a table per element and a tag field per enum.
//! RON's parser reports line and column for syntax and type errors; errors
//! of meaning are placed by [`locate`], so every error names its position.

pub mod build;
pub mod constraints;
mod error;
pub mod locate;
pub mod model;
pub mod pair;

pub use build::{BuildError, PathStep};
pub use error::{Position, SceneError, SceneErrorKind};
pub use model::{
    CollisionPolicy, Element, FrictionModel, IntegratorSettings, PairLawModel, Scene, V3,
};

use phasespace_sim::ParticleSystem;
use std::path::{Path, PathBuf};

/// A scene read from a file and the system built from it.
#[derive(Clone, Debug)]
pub struct LoadedScene {
    /// Where it came from.
    pub file: PathBuf,
    /// The scene as written (name filled from the file stem when empty).
    pub scene: Scene,
    /// The particle system it describes, at `t = 0`.
    pub system: ParticleSystem,
}

/// Parse a scene from RON text (syntax and types only, no semantic checks).
pub fn parse(src: &str, file: impl AsRef<Path>) -> Result<Scene, SceneError> {
    ron::from_str::<Scene>(src).map_err(|e| {
        let position = Position {
            line: e.position.line.max(1),
            column: e.position.col.max(1),
        };
        let (message, expected) = describe(&e.code);
        SceneError::at(
            file.as_ref(),
            position,
            SceneErrorKind::Syntax,
            message,
            expected,
        )
    })
}

/// Split RON's message into what is wrong and what was expected.
fn describe(code: &ron::Error) -> (String, Option<String>) {
    let text = code.to_string();
    match text.split_once(", expected ") {
        Some((what, expected)) => (what.to_string(), Some(expected.to_string())),
        None => (text, None),
    }
}

/// Parse and build a scene from RON text; `file` names it in errors.
pub fn from_str(src: &str, file: impl AsRef<Path>) -> Result<LoadedScene, SceneError> {
    from_str_with(src, file, &constraints::Registry::global())
}

/// [`from_str`] with the constraints of `registry`.
pub fn from_str_with(
    src: &str,
    file: impl AsRef<Path>,
    registry: &constraints::Registry,
) -> Result<LoadedScene, SceneError> {
    let file = file.as_ref();
    let mut scene = parse(src, file)?;
    let system = scene.build_with(registry).map_err(|b| {
        let steps: Vec<locate::Step<'_>> = b
            .path
            .iter()
            .map(|s| match s {
                PathStep::Field(f) => locate::Step::Field(f),
                PathStep::Item(i) => locate::Step::Item(*i),
            })
            .collect();
        let offset = locate::offset(src, &steps);
        SceneError::at(
            file,
            Position::of_offset(src, offset),
            SceneErrorKind::Invalid,
            b.message,
            b.expected,
        )
    })?;
    if scene.name.is_empty() {
        scene.name = file
            .file_stem()
            .map_or_else(|| "scene".into(), |s| s.to_string_lossy().into_owned());
    }
    Ok(LoadedScene {
        file: file.to_path_buf(),
        scene,
        system,
    })
}

/// Read, parse and build the scene file at `path`.
pub fn load(path: impl AsRef<Path>) -> Result<LoadedScene, SceneError> {
    load_with(path, &constraints::Registry::global())
}

/// [`load`] with the constraints of `registry`.
pub fn load_with(
    path: impl AsRef<Path>,
    registry: &constraints::Registry,
) -> Result<LoadedScene, SceneError> {
    let path = path.as_ref();
    let src = std::fs::read_to_string(path).map_err(|e| SceneError {
        file: path.to_path_buf(),
        position: None,
        kind: SceneErrorKind::Io(e.to_string()),
        message: "the file could not be read".into(),
        expected: None,
    })?;
    from_str_with(&src, path, registry)
}

/// The scene as RON text, one element per line, that [`parse`] reads back
/// to an equal [`Scene`].
pub fn to_string(scene: &Scene) -> String {
    let config = ron::ser::PrettyConfig::new()
        .depth_limit(2)
        .struct_names(true)
        .separate_tuple_members(false);
    ron::ser::to_string_pretty(scene, config).expect("a scene always serialises")
}

/// Write `scene` to `path` as RON.
pub fn save(scene: &Scene, path: impl AsRef<Path>) -> std::io::Result<()> {
    std::fs::write(path, to_string(scene) + "\n")
}
