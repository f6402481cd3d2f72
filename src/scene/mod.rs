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
//!
//! # What the reader accepts
//!
//! - UTF-8 text; a file that is not is refused at the line and column of
//!   its first invalid byte ([`from_bytes`], [`load`]).
//! - An optional field is written as its plain value — `rest: 1.0`,
//!   `at: (0.0, 1.0, 0.0)`, `rtol: 1e-8` — or as `Some(1.0)`; leaving it
//!   out, or `None`, gives its default (RON's `implicit_some` extension,
//!   enabled for every scene file).
//! - Nesting is bounded: a bracket the scene's types do not allow is an
//!   error where it opens, and RON's recursion limit (128 levels) bounds
//!   the parser's depth in any case, so no text overflows the stack.
//!
//! Every error, of any text, carries a position inside the file: a line
//! from 1 to the number of lines, a column from 1 to one past the line's
//! last character (columns count characters, not bytes).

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

/// The RON options of scene files: optional fields without `Some(…)`.
fn options() -> ron::Options {
    ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME)
}

/// Parse a scene from RON text (syntax and types only, no semantic checks).
pub fn parse(src: &str, file: impl AsRef<Path>) -> Result<Scene, SceneError> {
    if src.trim().is_empty() {
        return Err(SceneError::at(
            file.as_ref(),
            Position::of_offset(src, src.len()),
            SceneErrorKind::Syntax,
            "the file holds no scene",
            Some("a `Scene(duration: …, integrator: …, elements: […])`".into()),
        ));
    }
    options().from_str::<Scene>(src).map_err(|e| {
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

/// Parse and build a scene from the bytes of a file; text that is not
/// UTF-8 is an error at its first invalid byte.
pub fn from_bytes(bytes: &[u8], file: impl AsRef<Path>) -> Result<LoadedScene, SceneError> {
    from_bytes_with(bytes, file, &constraints::Registry::global())
}

/// [`from_bytes`] with the constraints of `registry`.
pub fn from_bytes_with(
    bytes: &[u8],
    file: impl AsRef<Path>,
    registry: &constraints::Registry,
) -> Result<LoadedScene, SceneError> {
    let file = file.as_ref();
    let src = std::str::from_utf8(bytes).map_err(|e| {
        let valid = e.valid_up_to();
        let before = std::str::from_utf8(&bytes[..valid]).unwrap_or_default();
        SceneError::at(
            file,
            Position::of_offset(before, valid),
            SceneErrorKind::Syntax,
            format!(
                "byte {valid} (0x{:02x}) is not UTF-8 text",
                bytes.get(valid).copied().unwrap_or(0)
            ),
            Some("a UTF-8 text file".into()),
        )
    })?;
    from_str_with(src, file, registry)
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
    let bytes = std::fs::read(path).map_err(|e| SceneError {
        file: path.to_path_buf(),
        position: None,
        kind: SceneErrorKind::Io(e.to_string()),
        message: "the file could not be read".into(),
        expected: None,
    })?;
    from_bytes_with(&bytes, path, registry)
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
