//! Where a study writes: its output directory, CSV files, PNGs and the one-line JSON summary.

use crate::StudyError;
use plant_sim::closed_loop::HopRecord;
use plant_sim::realism::DEFAULT_PROFILE;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The output directory: `--out` if given, else `out/study-<name>/`; created if missing.
pub fn out_dir(out: Option<&Path>, name: &str) -> Result<PathBuf, StudyError> {
    let dir = match out {
        Some(p) => p.to_path_buf(),
        None => PathBuf::from(format!("out/study-{name}")),
    };
    if dir.exists() && !dir.is_dir() {
        return Err(StudyError::Input(format!(
            "--out {}: exists and is not a directory",
            dir.display()
        )));
    }
    std::fs::create_dir_all(&dir).map_err(|e| {
        StudyError::Input(format!("--out {}: cannot create it: {e}", dir.display()))
    })?;
    Ok(dir)
}

/// A CSV table built in memory and written at once.
pub struct Csv {
    text: String,
    columns: usize,
}

impl Csv {
    pub fn new(header: &[&str]) -> Self {
        Csv {
            text: header.join(",") + "\n",
            columns: header.len(),
        }
    }

    /// One row of numbers, written with enough digits to round-trip.
    pub fn row(&mut self, values: &[f64]) {
        debug_assert_eq!(values.len(), self.columns, "CSV row width");
        for (i, v) in values.iter().enumerate() {
            if i > 0 {
                self.text.push(',');
            }
            let _ = write!(self.text, "{v}");
        }
        self.text.push('\n');
    }

    pub fn write(&self, path: &Path) -> Result<(), StudyError> {
        std::fs::write(path, &self.text)
            .map_err(|e| StudyError::Runtime(format!("cannot write {}: {e}", path.display())))
    }
}

/// A per-hop CSV table: hop, ground, desired and achieved apex, clearance, then the `extra`
/// columns, whose values `row` gives for each hop.
pub fn hops_csv<const N: usize>(
    hops: &[HopRecord],
    extra: [&str; N],
    row: impl Fn(&HopRecord) -> [f64; N],
) -> Csv {
    let first = [
        "hop",
        "ground_m",
        "desired_apex_m",
        "achieved_apex_m",
        "clearance_m",
    ];
    let mut csv = Csv::new(&[&first[..], &extra[..]].concat());
    for (i, h) in hops.iter().enumerate() {
        let common = [
            i as f64,
            h.ground_m,
            h.desired_apex_m,
            h.achieved_apex_m,
            h.clearance_m,
        ];
        csv.row(&[&common[..], &row(h)[..]].concat());
    }
    csv
}

/// Adds to a study's JSON summary the realism profile it ran on (`robot` without `--realism`)
/// and, for a closed-loop study, how many stances fell back; nothing on `--realism ideal`, so the
/// idealised summary stays as it was before profiles existed.
pub fn note_realism(
    summary: &mut serde_json::Value,
    realism: Option<&Path>,
    plan_fallbacks: Option<usize>,
) {
    let name = realism.map_or(DEFAULT_PROFILE.into(), |p| p.display().to_string());
    if name == "ideal" {
        return;
    }
    summary["realism"] = serde_json::json!(name);
    if let Some(n) = plan_fallbacks {
        summary["plan_fallbacks"] = serde_json::json!(n);
    }
}

/// Map a plotting failure to a run-time error naming the file.
pub fn plot_error(path: &Path, e: crate::plot::PlotError) -> StudyError {
    StudyError::Runtime(format!("cannot draw {}: {e}", path.display()))
}

/// Print the JSON summary as the last line of stdout.
pub fn print_json(value: &serde_json::Value) {
    println!("{value}");
}

/// Say on stderr which files a study wrote, so stdout stays for the table and the JSON.
pub fn report_files(files: &[PathBuf]) {
    for f in files {
        eprintln!("wrote {}", f.display());
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;

    #[test]
    fn csv_rows_follow_the_header() {
        let mut c = Csv::new(&["a", "b"]);
        c.row(&[1.0, 0.25]);
        assert_eq!(c.text, "a,b\n1,0.25\n");
    }

    #[test]
    fn out_dir_refuses_a_file() {
        let f = std::env::temp_dir().join(format!("hopper-out-file-{}", std::process::id()));
        std::fs::write(&f, "x").unwrap();
        let r = out_dir(Some(&f), "t");
        std::fs::remove_file(&f).unwrap();
        assert!(matches!(r, Err(StudyError::Input(_))));
    }
}
