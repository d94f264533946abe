//! Sample files as training examples: the one loader `train` and `score` share
//! (`samples::read_all`, then each sample as an [`Example`]).

use std::path::PathBuf;

use samples::{SampleError, format_error, read_all};

use crate::Graph;
use crate::training::Example;

/// The examples of `files` ([`read_all`]) for training and scoring, and their history;
/// the files must hold the features the models read (`predict_api::FEATURE_NAMES`, in
/// order).
pub fn load_examples(files: &[PathBuf]) -> Result<(Vec<Example>, usize), SampleError> {
    let set = read_all(files)?;
    let Some(first) = set.first() else {
        return Ok((Vec::new(), 0));
    };
    if first.header.feature_names != predict_api::FEATURE_NAMES {
        return Err(format_error(
            &first.path,
            format!(
                "features {:?}, but the models read {:?}",
                first.header.feature_names,
                predict_api::FEATURE_NAMES
            ),
        ));
    }
    let history = first.header.history;
    let per_step = first.header.feature_names.len();
    let examples = set
        .into_iter()
        .flat_map(|file| file.samples)
        .map(|s| Example {
            graph: Graph {
                nodes: usize::from(s.nodes),
                history,
                features_per_step: per_step,
                features: s.features,
            },
            class: usize::from(s.class),
            y: s.y,
            run: s.run,
        })
        .collect();
    Ok((examples, history))
}

#[cfg(test)]
mod tests {
    use super::*;
    use samples::{Sample, SampleHeader, SceneInfo};

    fn header() -> SampleHeader {
        SampleHeader {
            feature_names: predict_api::FEATURE_NAMES
                .iter()
                .map(|s| (*s).to_owned())
                .collect(),
            history: 2,
            scenes: vec![SceneInfo {
                id: "s".into(),
                family: "f".into(),
                regulation: "r".into(),
            }],
            count: 0,
            provenance: serde_json::json!({}),
        }
    }

    fn sample(run: u32) -> Sample {
        let per_node = 2 * predict_api::FEATURE_NAMES.len();
        Sample {
            scene: 0,
            run,
            time: run as f32,
            nodes: 2,
            interactive: true,
            event_kind: 0,
            class: 1,
            y: [1.0, 2.0, 3.0],
            features: vec![0.5; 2 * per_node],
            mask: vec![1; 2 * 2],
        }
    }

    #[test]
    fn an_empty_file_in_the_middle_numbers_runs_the_same_for_export_train_and_score() {
        let dir = tempfile::tempdir().expect("tempdir");
        let files: Vec<PathBuf> = ["a.diab", "empty.diab", "b.diab"]
            .iter()
            .map(|n| dir.path().join(n))
            .collect();
        samples::write(&files[0], &header(), &[sample(0), sample(1), sample(1)]).expect("a");
        samples::write(&files[1], &header(), &[]).expect("empty");
        samples::write(&files[2], &header(), &[sample(0), sample(2)]).expect("b");
        // export reads the set through read_all …
        let exported: Vec<u32> = read_all(&files)
            .expect("read")
            .iter()
            .flat_map(|f| f.samples.iter().map(|s| s.run))
            .collect();
        // … train and score through load_examples.
        let (examples, history) = load_examples(&files).expect("load");
        let trained: Vec<u32> = examples.iter().map(|e| e.run).collect();
        // a's runs 0–1, then b's shifted past them: the empty file adds none.
        assert_eq!(exported, [0, 1, 1, 2, 4]);
        assert_eq!(trained, exported);
        assert_eq!(history, 2);
    }

    #[test]
    fn a_file_with_another_layout_or_features_the_models_do_not_read_is_named() {
        let dir = tempfile::tempdir().expect("tempdir");
        let (a, b) = (dir.path().join("a.diab"), dir.path().join("b.diab"));
        samples::write(&a, &header(), &[sample(0)]).expect("a");
        let mut three = header();
        three.history = 3;
        let per_node = 3 * predict_api::FEATURE_NAMES.len();
        let long = Sample {
            features: vec![0.5; 2 * per_node],
            mask: vec![1; 2 * 3],
            ..sample(0)
        };
        samples::write(&b, &three, &[long]).expect("b");
        let err = read_all(&[a, b.clone()]).expect_err("mixed").to_string();
        assert!(
            err.starts_with(&b.display().to_string()) && err.contains("history 3"),
            "{err}"
        );
        let mut other = header();
        other.feature_names.reverse();
        samples::write(&b, &other, &[sample(0)]).expect("b");
        let err = load_examples(std::slice::from_ref(&b))
            .expect_err("other")
            .to_string();
        assert!(err.contains("but the models read"), "{err}");
        // export takes any one layout.
        assert!(read_all(&[b]).is_ok());
    }
}
