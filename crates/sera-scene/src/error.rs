//! The one error type of `sera-scene`.

use std::path::PathBuf;

/// Errors from building a scene or from queries on user input.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SceneError {
    /// Loading an arm's robot failed, or its joint values are invalid.
    #[error("{context}")]
    Robot {
        /// Which arm or file.
        context: String,
        /// The robot-level error (boxed: it is large and rare).
        #[source]
        source: Box<sera_robot::RobotError>,
    },
    /// A scene file could not be read.
    #[error("cannot read scene {path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// A TOML scene file is malformed or has an unknown key (the message names line and key).
    #[error("scene file {file}: {message}")]
    Toml {
        /// The file.
        file: String,
        /// The parser's message, with line, column and key.
        message: String,
    },
    /// A scene field has an invalid value.
    #[error("scene {scene}: field '{field}': {message}")]
    Invalid {
        /// The scene name or file.
        scene: String,
        /// The offending field, e.g. `box[0].size`.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// `builtin:NAME` names no scene shipped with sera.
    #[error("unknown builtin scene '{name}' (available: {available})")]
    UnknownBuiltin {
        /// The requested name.
        name: String,
        /// Available names, separated by ", ".
        available: String,
    },
    /// Wrong number of joint vectors for the scene's arms.
    #[error("scene has {expected} arms but {got} joint vectors were given")]
    ArmCount {
        /// Arms in the scene.
        expected: usize,
        /// Vectors given.
        got: usize,
    },
    /// A mesh could not be turned into a collision shape.
    #[error("link '{link}': cannot build a collision shape from mesh {path}: {message}")]
    Shape {
        /// The link.
        link: String,
        /// The mesh file.
        path: PathBuf,
        /// Why.
        message: String,
    },
}

/// `Result` with [`SceneError`].
pub type Result<T> = std::result::Result<T, SceneError>;
