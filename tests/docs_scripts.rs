//! The job scripts that docs/training.md shows are the files of `docs/slurm/`, quoted
//! whole: `.ci/slurm-jobs` submits those files to a real (one-node) Slurm, so what the
//! documentation shows is what CI runs.

use std::path::Path;

/// The bodies of the fenced `bash` blocks of a Markdown text.
fn bash_blocks(markdown: &str) -> Vec<String> {
    let mut blocks = Vec::new();
    let mut current: Option<String> = None;
    for line in markdown.lines() {
        match (&mut current, line) {
            (None, "```bash") => current = Some(String::new()),
            (Some(_), "```") => blocks.extend(current.take()),
            (Some(block), _) => {
                block.push_str(line);
                block.push('\n');
            }
            (None, _) => {}
        }
    }
    blocks
}

#[test]
fn training_md_quotes_each_slurm_script_whole() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let docs = std::fs::read_to_string(root.join("docs/training.md")).unwrap();
    let blocks = bash_blocks(&docs);
    for script in ["study.sbatch", "train-mpi.sbatch"] {
        let path = root.join("docs/slurm").join(script);
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(
            blocks.contains(&text),
            "docs/training.md shows no bash block equal to {}",
            path.display()
        );
        assert!(
            docs.contains(&format!("](slurm/{script})")),
            "docs/training.md does not link {script}"
        );
    }
}
