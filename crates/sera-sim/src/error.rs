//! The one error type of `sera-sim`: what a controller or the simulator cannot be built
//! from, naming the arm, the scene and the roadmap involved.

/// Errors building perception, a controller or an episode.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// The scene has no arm of that index (a roadmap or role pointing past the scene).
    #[error("the scene has no arm {arm} (it has {arms})")]
    NoArm {
        /// The index asked for.
        arm: usize,
        /// How many arms the scene has.
        arms: usize,
    },
    /// The scene could not be cut down to what the arm knows.
    #[error(transparent)]
    Scene(#[from] sera_scene::SceneError),
    /// The roadmap does not fit the scene.
    #[error(transparent)]
    Graph(#[from] sera_graph::GraphError),
    /// The thread that updates the estimate of arm_1 beside the cycle could not start.
    #[error("cannot start the estimate's thread: {0}")]
    Thread(#[from] std::io::Error),
}
