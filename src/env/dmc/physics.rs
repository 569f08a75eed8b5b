//! A thin layer over mujoco-rs that steps and resets a model the way dm_control's
//! `mujoco.Physics` does (its default "legacy step").
//!
//! dm_control keeps `mjData` "up to date" after every control step: with the Euler
//! integrator it assumes `mj_step1` has already run for the current state, so a control
//! step is `mj_step2`, then `n_sub_steps - 1` times `mj_step`, then `mj_step1`; with RK4
//! it is `n_sub_steps` times `mj_step`, then `mj_step1`. Either way the position- and
//! velocity-dependent quantities (body frames, site positions, position and velocity
//! sensors) match the new state, while acceleration-stage quantities (touch sensors) are
//! those of the last sub-step. We follow the same call sequence, so the floating-point
//! results are those of dm_control itself.

use std::path::Path;

use mujoco_rs::prelude::{MjData, MjModel, MjtDisableBit, MjtIntegrator, MjtObjBase};

use crate::env::EnvError;

/// The simulator data with its owned model.
pub(crate) type Data = MjData<Box<MjModel>>;

/// A loaded model and its simulation state, stepped as dm_control does.
pub(crate) struct Physics {
    /// MuJoCo's data (owns the model).
    pub(crate) data: Data,
    /// Physics steps per control step.
    n_sub_steps: usize,
    /// Whether the model uses the RK4 integrator (changes the step sequence).
    rk4: bool,
}

impl Physics {
    /// Loads `path`; `control_timestep` (seconds) sets the number of sub-steps as
    /// dm_control's `compute_n_steps` does (`None`: one physics step per control step).
    pub(crate) fn load(
        task: &str,
        path: &Path,
        control_timestep: Option<f64>,
    ) -> Result<Self, EnvError> {
        // mujoco-rs panics at model load when the linked library is not the one it was
        // generated for; check first so the user gets an error instead.
        // SAFETY: mj_version is a pure query of the linked library.
        let linked = unsafe { mujoco_rs::mujoco_c::mj_version() };
        let expected = mujoco_rs::mujoco_c::mjVERSION_HEADER;
        if u32::try_from(linked).ok() != Some(expected) {
            return Err(EnvError::Unavailable {
                name: task.to_string(),
                how: format!(
                    "the linked MuJoCo library is version {}, but mujoco-rs 7.0.0 needs {}; \
                     run `scripts/setup-mujoco --force` and rebuild",
                    version_string(linked as u32),
                    version_string(expected)
                ),
            });
        }
        if !path.is_file() {
            return Err(EnvError::Unavailable {
                name: task.to_string(),
                how: format!(
                    "model file {} not found; run `scripts/setup-mujoco` (or set \
                     DOIE_MUJOCO_DIR to a folder holding suite/{task}.xml)",
                    path.display()
                ),
            });
        }
        let model = MjModel::from_xml(path).map_err(|e| {
            EnvError::Other(format!(
                "MuJoCo could not load {} for task '{task}': {e}",
                path.display()
            ))
        })?;
        let timestep = model.opt().timestep;
        let n_sub_steps = match control_timestep {
            None => 1,
            Some(c) => compute_n_steps(c, timestep).ok_or_else(|| {
                EnvError::Other(format!(
                    "task '{task}': control timestep {c} is not a multiple of the physics \
                     timestep {timestep}"
                ))
            })?,
        };
        let rk4 = model.opt().integrator == MjtIntegrator::mjINT_RK4 as i32;
        Ok(Physics {
            data: MjData::new(Box::new(model)),
            n_sub_steps,
            rk4,
        })
    }

    /// Physics steps per control step.
    #[cfg(test)]
    pub(crate) fn n_sub_steps(&self) -> usize {
        self.n_sub_steps
    }

    /// The model.
    pub(crate) fn model(&self) -> &MjModel {
        self.data.model()
    }

    /// Resets to the model's default state (`mj_resetData`) and runs `mj_forward` with
    /// actuation disabled (dm_control's `Physics.reset`).
    pub(crate) fn reset(&mut self) {
        self.data.reset();
        self.forward_without_actuation();
    }

    /// `mj_forward` with the actuation stage disabled (dm_control's `after_reset`).
    pub(crate) fn forward_without_actuation(&mut self) {
        let flag = MjtDisableBit::mjDSBL_ACTUATION as i32;
        let before = self.data.model_opt().disableflags;
        self.data.model_opt_mut().disableflags = before | flag;
        self.data.forward();
        self.data.model_opt_mut().disableflags = before;
    }

    /// One control step with `ctrl` already written to `data.ctrl`.
    pub(crate) fn step(&mut self) {
        if self.rk4 {
            for _ in 0..self.n_sub_steps {
                self.data.step();
            }
        } else {
            self.data.step2();
            for _ in 1..self.n_sub_steps {
                self.data.step();
            }
        }
        self.data.step1();
    }

    /// Index of a named object, or an error naming it.
    pub(crate) fn id(&self, kind: MjtObjBase, name: &str) -> Result<usize, EnvError> {
        self.model().name_to_id(kind, name).ok_or_else(|| {
            EnvError::Other(format!(
                "model has no {kind:?} named '{name}' (wrong model file?)"
            ))
        })
    }

    /// Address in `qpos` of a named joint.
    pub(crate) fn qpos_adr(&self, joint: &str) -> Result<usize, EnvError> {
        let j = self.id(MjtObjBase::mjOBJ_JOINT, joint)?;
        Ok(self.model().jnt_qposadr()[j] as usize)
    }

    /// Names of the joints, in model order (one coordinate each in these models).
    pub(crate) fn joint_names(&self) -> Vec<String> {
        let m = self.model();
        (0..m.ffi().njnt as usize)
            .map(|j| {
                m.id_to_name(MjtObjBase::mjOBJ_JOINT, j)
                    .map(str::to_string)
                    .unwrap_or_else(|| format!("joint{j}"))
            })
            .collect()
    }
}

/// `3017000` -> `3.17.0` (MuJoCo's `mj_version` encoding).
fn version_string(v: u32) -> String {
    format!("{}.{}.{}", v / 1_000_000, v / 1000 % 1000, v % 1000)
}

/// dm_control's `compute_n_steps`: the integer ratio of the control to the physics
/// timestep, if it is one within 1e-8.
pub(crate) fn compute_n_steps(control_timestep: f64, physics_timestep: f64) -> Option<usize> {
    if !(control_timestep > 0.0 && physics_timestep > 0.0) || control_timestep < physics_timestep {
        return None;
    }
    let ratio = control_timestep / physics_timestep;
    let rounded = ratio.round();
    if (ratio - rounded).abs() > 1e-8 {
        return None;
    }
    Some(rounded as usize)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn version_numbers_are_decoded() {
        assert_eq!(version_string(3_017_000), "3.17.0");
        assert_eq!(version_string(2_003_007), "2.3.7");
    }

    #[test]
    fn sub_steps_are_integer_ratios() {
        assert_eq!(compute_n_steps(0.02, 0.002), Some(10));
        assert_eq!(compute_n_steps(0.02, 0.005), Some(4));
        assert_eq!(compute_n_steps(0.02, 0.02), Some(1));
        assert_eq!(compute_n_steps(0.02, 0.003), None);
        assert_eq!(compute_n_steps(0.001, 0.002), None);
    }
}
