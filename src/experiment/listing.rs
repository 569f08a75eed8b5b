//! The text of `doie presets`, generated from the settings' declarations: the tasks,
//! the methods, every key with its default, description and allowed values, and the
//! keys whose task presets differ from the default, per task.

use std::fmt::Write as _;

use crate::choice::{canonical_names, Choice};
use crate::env::Task;

use super::presets::{self, Profile};
use super::settings::{self, ConfigError, Method, UncheckedSettings};

/// The listing; with a task, that task's (and method's and agent's) resolved settings
/// as TOML.
pub fn presets(
    task: Option<String>,
    method: String,
    agent: Option<String>,
    profile: Profile,
) -> Result<String, ConfigError> {
    let mut out = String::new();
    if let Some(task) = task {
        let s = super::SettingsRequest {
            task: Some(task.clone()),
            method: Some(method.clone()),
            agent,
            profile,
            ..Default::default()
        }
        .resolve()?;
        let label = s.label();
        let _ = writeln!(out, "# {task} / {label} ({profile} profile)");
        out.push_str(&s.to_toml());
        return Ok(out);
    }
    out.push_str("Tasks:\n");
    for (name, t) in Task::all() {
        let avail = if t.is_available() {
            ""
        } else {
            "  (needs the mujoco feature)"
        };
        let _ = writeln!(out, "  {name}{avail}");
    }
    out.push_str("\nMethods:\n");
    for (name, m) in Method::all() {
        let _ = writeln!(out, "  {name:<16} {}", m.doc());
    }
    out.push_str("\nSettings (--set key=value; defaults before task presets):\n");
    let defaults = UncheckedSettings::defaults(Task::PointMaze, Method::Doie);
    for k in settings::keys() {
        let d = match k.key {
            "run.task" | "run.method" => "(required)".to_string(),
            key => defaults.get(key).map(|v| v.to_string()).unwrap_or_default(),
        };
        let _ = writeln!(out, "  {:<28} {:<14} {} [{}]", k.key, d, k.doc(), k.kind);
    }
    let _ = writeln!(
        out,
        "\nPer-task presets ({} profile), keys that differ from the default:",
        profile
    );
    let tasks = canonical_names::<Task>();
    let _ = write!(out, "  {:<26}", "");
    for t in &tasks {
        let _ = write!(out, "{t:>13}");
    }
    out.push('\n');
    let resolved: Vec<UncheckedSettings> = Task::all()
        .iter()
        .map(|(_, t)| presets::resolve(*t, Method::Doie, profile))
        .collect();
    for k in settings::keys().filter(|k| k.key != "run.task") {
        let values: Vec<String> = resolved
            .iter()
            .map(|s| s.get(k.key).map(|v| v.to_string()).unwrap_or_default())
            .collect();
        let default = defaults
            .get(k.key)
            .map(|v| v.to_string())
            .unwrap_or_default();
        if values.iter().all(|v| *v == default) {
            continue;
        }
        let _ = write!(out, "  {:<26}", k.key);
        for v in values {
            let _ = write!(out, "{v:>13}");
        }
        out.push('\n');
    }
    out.push_str("\n`doie presets --task T --method M [--profile release]` prints a run's resolved settings.\n");
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_listing_holds_every_key_and_the_profiles_numbers() {
        let paper = presets(None, "doie".into(), None, Profile::Paper).unwrap();
        for k in settings::keys() {
            assert!(paper.contains(k.key), "{} missing", k.key);
        }
        for (name, _) in Method::all() {
            assert!(paper.contains(name), "method {name} missing");
        }
        // MountainCar's d0 differs between the profiles (0.3 paper, 0.25 release).
        let release = presets(None, "doie".into(), None, Profile::Release).unwrap();
        // The per-task table comes after the list of settings: its row is the last.
        let d0_row = |t: &str| {
            t.lines()
                .rfind(|l| l.trim_start().starts_with("explore.doie.d0 "))
                .unwrap()
                .to_string()
        };
        assert!(d0_row(&paper).contains("0.3") && !d0_row(&paper).contains("0.25"));
        assert!(d0_row(&release).contains("0.25"));
        let one = presets(
            Some("mountaincar".into()),
            "doie-shaped".into(),
            None,
            Profile::Paper,
        );
        assert!(one.unwrap().contains("q_max_shape = \"shaped\""));
        let td3 = presets(
            Some("hopper".into()),
            "rnd".into(),
            Some("td3".into()),
            Profile::Paper,
        );
        let td3 = td3.unwrap();
        assert!(
            td3.contains("# hopper / td3-rnd") && td3.contains("[explore.rnd]\nscaling = 0.003"),
            "{td3}"
        );
        assert!(presets(Some("nowhere".into()), "doie".into(), None, Profile::Paper).is_err());
    }
}
