//! One row of `metrics.csv` per episode: [`MetricsRow`], its header with units
//! ([`header`]), and reading a row back from the file's cells
//! ([`MetricsRow::from_cells`]).

/// One row of `metrics.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricsRow {
    /// Episode number, from 1.
    pub episode: usize,
    /// Environment (agent) steps so far.
    pub env_steps: usize,
    /// Return of the training episode.
    pub train_return: f64,
    /// Whether the training episode reached the goal.
    pub train_success: bool,
    /// Mean return of the evaluation episodes (NaN without evaluation).
    pub eval_return: f64,
    /// Share of evaluation episodes that reached the goal (NaN without evaluation).
    pub eval_success: f64,
    /// Size of the epsilon-cover of visited states so far.
    pub exploration: usize,
    /// Tasks on a plane: visited cells of the coverage grid (None elsewhere).
    pub coverage: Option<usize>,
    /// Mean Q(s, a) over this episode's updates (NaN without updates).
    pub mean_q: f64,
    /// Mean loss over this episode's updates (NaN without updates).
    pub loss: f64,
    /// Explorer statistics, aligned with the explorer's `stat_names`.
    pub explorer: Vec<f64>,
    /// Seconds in the training episode (acting and stepping).
    pub time_interaction: f64,
    /// Seconds in updates.
    pub time_updates: f64,
    /// Seconds of the updates spent in the explorer's optimistic values.
    pub time_optimism: f64,
    /// Seconds in evaluation.
    pub time_eval: f64,
}

/// Column names of the fixed part of `metrics.csv`, each with its unit in brackets.
pub const FIXED_COLUMNS: &[&str] = &[
    "episode[#]",
    "env_steps[steps]",
    "train_return[reward]",
    "train_success[0/1]",
    "eval_return[reward]",
    "eval_success[fraction]",
    "exploration[cover points]",
    "coverage[cells of 40x40]",
    "mean_q[value]",
    "loss[mse]",
];

/// Timing column names (at the end of each row); they end in `[s]`.
pub const TIME_COLUMNS: &[&str] = &[
    "time_interaction[s]",
    "time_updates[s]",
    "time_optimism[s]",
    "time_eval[s]",
];

/// The full header for an explorer's statistics names.
pub fn header(explorer_stats: &[String]) -> Vec<String> {
    FIXED_COLUMNS
        .iter()
        .map(|s| s.to_string())
        .chain(explorer_stats.iter().cloned())
        .chain(TIME_COLUMNS.iter().map(|s| s.to_string()))
        .collect()
}

/// Whether header cell `h` names column `name` (`name` itself, or `name[unit]`).
pub fn names_column(h: &str, name: &str) -> bool {
    h == name || (h.starts_with(name) && h[name.len()..].starts_with('['))
}

/// A `metrics.csv` that does not have this version's layout.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct RowError(pub String);

impl MetricsRow {
    /// The row's cells as text, in [`header`] order (NaN as an empty cell).
    pub fn cells(&self) -> Vec<String> {
        let f = |x: f64| {
            if x.is_nan() {
                String::new()
            } else {
                format!("{x}")
            }
        };
        let mut c = vec![
            self.episode.to_string(),
            self.env_steps.to_string(),
            f(self.train_return),
            u8::from(self.train_success).to_string(),
            f(self.eval_return),
            f(self.eval_success),
            self.exploration.to_string(),
            self.coverage.map(|c| c.to_string()).unwrap_or_default(),
            f(self.mean_q),
            f(self.loss),
        ];
        c.extend(self.explorer.iter().map(|&x| f(x)));
        for t in [
            self.time_interaction,
            self.time_updates,
            self.time_optimism,
            self.time_eval,
        ] {
            c.push(format!("{t:.6}"));
        }
        c
    }

    /// Reads a row back from its cells as numbers (empty cells NaN), checking the
    /// header's layout: the fixed columns, the explorer's, then the timing columns.
    pub fn from_cells(header: &[String], cells: &[f64]) -> Result<MetricsRow, RowError> {
        let (nf, nt) = (FIXED_COLUMNS.len(), TIME_COLUMNS.len());
        let layout_ok = header.len() >= nf + nt
            && header[..nf].iter().zip(FIXED_COLUMNS).all(|(h, f)| h == f)
            && header[header.len() - nt..]
                .iter()
                .zip(TIME_COLUMNS)
                .all(|(h, f)| h == f);
        if !layout_ok {
            return Err(RowError(format!(
                "header does not have the metrics layout (fixed columns {}, explorer columns, then {})",
                FIXED_COLUMNS.join(","),
                TIME_COLUMNS.join(",")
            )));
        }
        if cells.len() != header.len() {
            return Err(RowError(format!(
                "a row has {} cells, the header {}",
                cells.len(),
                header.len()
            )));
        }
        let count = |i: usize| -> Result<usize, RowError> {
            let x = cells[i];
            if x.is_finite() && x >= 0.0 && x.fract() == 0.0 {
                Ok(x as usize)
            } else {
                Err(RowError(format!("{} = {x} is not a count", header[i])))
            }
        };
        let t = header.len() - nt;
        Ok(MetricsRow {
            episode: count(0)?,
            env_steps: count(1)?,
            train_return: cells[2],
            train_success: cells[3] == 1.0,
            eval_return: cells[4],
            eval_success: cells[5],
            exploration: count(6)?,
            coverage: if cells[7].is_nan() {
                None
            } else {
                Some(count(7)?)
            },
            mean_q: cells[8],
            loss: cells[9],
            explorer: cells[nf..t].to_vec(),
            time_interaction: cells[t],
            time_updates: cells[t + 1],
            time_optimism: cells[t + 2],
            time_eval: cells[t + 3],
        })
    }

    /// The value of a column by name (with or without its unit), as in the file
    /// (NaN for an empty cell); `explorer_names` are the explorer's column names.
    pub fn value(&self, explorer_names: &[String], name: &str) -> Option<f64> {
        let fixed = [
            self.episode as f64,
            self.env_steps as f64,
            self.train_return,
            f64::from(u8::from(self.train_success)),
            self.eval_return,
            self.eval_success,
            self.exploration as f64,
            self.coverage.map_or(f64::NAN, |c| c as f64),
            self.mean_q,
            self.loss,
        ];
        let times = [
            self.time_interaction,
            self.time_updates,
            self.time_optimism,
            self.time_eval,
        ];
        let find = |cols: &[&str]| cols.iter().position(|h| names_column(h, name));
        if let Some(i) = find(FIXED_COLUMNS) {
            return Some(fixed[i]);
        }
        if let Some(i) = find(TIME_COLUMNS) {
            return Some(times[i]);
        }
        explorer_names
            .iter()
            .position(|h| names_column(h, name))
            .and_then(|i| self.explorer.get(i).copied())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row() -> MetricsRow {
        MetricsRow {
            episode: 3,
            env_steps: 150,
            train_return: -1.5,
            train_success: true,
            eval_return: f64::NAN,
            eval_success: 0.25,
            exploration: 7,
            coverage: None,
            mean_q: 0.125,
            loss: 2.0,
            explorer: vec![11.0, f64::NAN],
            time_interaction: 0.5,
            time_updates: 0.25,
            time_optimism: 0.125,
            time_eval: 1.0,
        }
    }

    #[test]
    fn a_row_reads_back_from_its_cells() {
        let names = vec!["cover[points]".to_string(), "k[s]".to_string()];
        let h = header(&names);
        let r = row();
        let cells: Vec<f64> = r
            .cells()
            .iter()
            .map(|c| c.parse().unwrap_or(f64::NAN))
            .collect();
        let back = MetricsRow::from_cells(&h, &cells).unwrap();
        // NaN != NaN: compare the text.
        assert_eq!(back.cells(), r.cells());
        assert_eq!(back.value(&names, "cover"), Some(11.0));
        assert_eq!(back.value(&names, "eval_success"), Some(0.25));
        assert_eq!(back.value(&names, "time_updates"), Some(0.25));
        assert_eq!(back.value(&names, "eval"), None, "a prefix is not a name");
        assert!(MetricsRow::from_cells(&h[1..], &cells[1..]).is_err());
        let mut bad = cells.clone();
        bad[0] = 1.5;
        assert!(MetricsRow::from_cells(&h, &bad).is_err());
    }
}
