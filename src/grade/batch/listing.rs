//! Which submissions a run grades, and the class a sharded run makes.
//!
//! In: the submissions folder (or several shards' output folders). Out: the [`Submission`]s in
//! order, a [`Shard`]'s share of them, and [`merge`]d results.
//!
//! Rules: submissions are the subfolders of the submissions folder, sorted by name (hidden ones
//! and macOS's `__MACOSX` skipped); a folder holding shader files itself is one submission
//! (Gradescope's `/autograder/submission`). `--shard K/N` takes the submissions whose index in
//! that order is `K - 1` modulo `N`, so shards are disjoint, cover the class and stay balanced.
//! Merged shards must have graded the same scenes against the same reference, and no
//! submission twice.

use std::path::{Path, PathBuf};

use super::super::{GradeError, Job, OutDir, SubmissionResult};
use crate::source::{self, LoadOptions};

/// One submission: its name (the folder's) and its folder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Submission {
    pub name: String,
    pub dir: PathBuf,
}

pub(super) fn has_shaders(dir: &Path) -> bool {
    source::shader_files_in(dir, &LoadOptions::default()).is_ok_and(|f| !f.is_empty())
}

/// The submissions in `dir` (see the module rules).
pub fn list_submissions(dir: &Path) -> Result<Vec<Submission>, GradeError> {
    let entries = std::fs::read_dir(dir).map_err(|source| GradeError::Read {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut subs: Vec<Submission> = entries
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_dir())
        .filter_map(|e| {
            let name = e.file_name().to_str()?.to_string();
            // `__MACOSX/`: the metadata folder of a zip made on macOS, not a submission.
            (!name.starts_with('.') && name != "__MACOSX").then(|| Submission {
                name,
                dir: e.path(),
            })
        })
        .collect();
    subs.sort_by(|a, b| a.name.cmp(&b.name));
    if has_shaders(dir) && !subs.iter().any(|s| has_shaders(&s.dir)) {
        let name = dir
            .canonicalize()
            .ok()
            .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
            .unwrap_or_else(|| "submission".into());
        // The folder the grader named: resolved, so a link there is the grader's choice.
        return Ok(vec![Submission {
            name,
            dir: dir.canonicalize().unwrap_or_else(|_| dir.to_path_buf()),
        }]);
    }
    if subs.is_empty() {
        return Err(GradeError::Usage(format!(
            "no submissions in {}: expected one subfolder per submission",
            dir.display()
        )));
    }
    Ok(subs)
}

/// `K/N`: the K-th of N shards, 1-based.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub k: usize,
    pub n: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Shard, String> {
        let (k, n) = s.split_once('/').ok_or("expected K/N, e.g. 2/4")?;
        let k: usize = k
            .trim()
            .parse()
            .map_err(|_| format!("bad shard index `{k}`"))?;
        let n: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("bad shard count `{n}`"))?;
        if n == 0 || k == 0 || k > n {
            return Err(format!("shard {k}/{n}: need 1 <= K <= N"));
        }
        Ok(Shard { k, n })
    }
}

impl Shard {
    pub fn select(self, subs: Vec<Submission>) -> Vec<Submission> {
        subs.into_iter()
            .enumerate()
            .filter(|(i, _)| i % self.n == self.k - 1)
            .map(|(_, s)| s)
            .collect()
    }
}

/// The results of several output folders (shards) as one class: the first folder's job, every
/// result with the folder it lives in, sorted by name. The folders must have graded the same
/// scenes against the same reference; a submission in two folders is an error.
pub fn merge(dirs: &[PathBuf]) -> Result<(Job, Vec<(OutDir, SubmissionResult)>), GradeError> {
    let mut job: Option<Job> = None;
    let mut all: Vec<(OutDir, SubmissionResult)> = Vec::new();
    for d in dirs {
        let out = OutDir::new(d);
        let j = Job::load(&out.job())?;
        if let Some(first) = &job {
            if first.scenes != j.scenes || first.reference_hash != j.reference_hash {
                return Err(GradeError::Usage(format!(
                    "{} graded other scenes or another reference than {}",
                    d.display(),
                    dirs[0].display()
                )));
            }
        } else {
            job = Some(j);
        }
        for r in out.results()? {
            if let Some((o, _)) = all.iter().find(|(_, x)| x.name == r.name) {
                return Err(GradeError::Usage(format!(
                    "submission `{}` is in both {} and {}",
                    r.name,
                    o.root.display(),
                    d.display()
                )));
            }
            all.push((out.clone(), r));
        }
    }
    let job = job.ok_or_else(|| GradeError::Usage("no output folders to merge".into()))?;
    all.sort_by(|a, b| a.1.name.cmp(&b.1.name));
    Ok((job, all))
}
