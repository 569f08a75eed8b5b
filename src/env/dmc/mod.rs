//! MuJoCo tasks (placeholder until the mujoco branch lands).
