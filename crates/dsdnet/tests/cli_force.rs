//! `--force` replaces only what dsdnet wrote: never the current folder, an ancestor of it, a
//! folder of the user's or an input of the command.

mod common;

use std::process::Command;

use common::{dsdnet, fails_with, generate, s};

#[test]
fn force_never_replaces_the_current_folder_its_parent_or_a_users_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let work = tmp.path().join("work");
    std::fs::create_dir(&work).unwrap();
    std::fs::write(work.join("thesis.tex"), "years of work").unwrap();
    for out in [".", ".."] {
        let o = Command::new(env!("CARGO_BIN_EXE_dsdnet"))
            .args([
                "generate", "--task", "cutting", "--count", "12", "--out", out, "--force",
            ])
            .current_dir(&work)
            .output()
            .unwrap();
        fails_with(&o, "current folder or one of its ancestors");
        assert!(work.join("thesis.tex").is_file());
    }
    // A folder dsdnet did not write (no manifest.json) is refused too; its own is replaced.
    let o = dsdnet(&[
        "generate",
        "--task",
        "cutting",
        "--count",
        "12",
        "--out",
        s(&work),
        "--force",
    ]);
    fails_with(&o, "was not written by dsdnet");
    assert!(work.join("thesis.tex").is_file());
    let data = tmp.path().join("data");
    generate("cutting", 12, &data, 0);
    let o = dsdnet(&[
        "generate",
        "--task",
        "cutting",
        "--count",
        "14",
        "--out",
        s(&data),
        "--force",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn an_output_is_never_an_input() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    generate("cutting", 12, &data, 0);
    let manifest = std::fs::read(data.join("manifest.json")).unwrap();
    let o = dsdnet(&[
        "train",
        "--data",
        s(&data),
        "--out",
        s(&data),
        "--force",
        "--epochs",
        "1",
    ]);
    fails_with(&o, "input of this command");
    assert_eq!(std::fs::read(data.join("manifest.json")).unwrap(), manifest);
    // The parent of the dataset holds it: refused as well.
    let o = dsdnet(&[
        "train",
        "--data",
        s(&data),
        "--out",
        s(tmp.path()),
        "--force",
        "--epochs",
        "1",
    ]);
    assert!(!o.status.success());
    assert!(data.join("manifest.json").is_file());

    let path = tmp.path().join("p.csv");
    std::fs::write(&path, "x,y\n0,0\n1,1\n2,0\n").unwrap();
    let o = dsdnet(&[
        "dmp",
        "fit",
        "--path",
        s(&path),
        "--n-bfs",
        "5",
        "--ay",
        "25",
        "--dt",
        "0.01",
        "--out",
        s(&path),
    ]);
    fails_with(&o, "input of this command");
    assert_eq!(
        std::fs::read_to_string(&path).unwrap(),
        "x,y\n0,0\n1,1\n2,0\n"
    );

    let demos = tmp.path().join("demos");
    std::fs::create_dir(&demos).unwrap();
    std::fs::write(demos.join("rec.csv"), "t,x\n").unwrap();
    let o = dsdnet(&[
        "import",
        "--demos",
        s(&demos),
        "--out",
        s(&demos),
        "--force",
    ]);
    fails_with(&o, "input of this command");
    assert!(demos.join("rec.csv").is_file());
}

#[test]
fn reproduce_never_writes_into_a_folder_of_the_users() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("U");
    // A file of the user's at the top, and one where reproduce would put its dataset.
    for file in ["notes.txt", "cutting/data/mine.csv"] {
        let path = out.join(file);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, "mine").unwrap();
        let o = dsdnet(&["reproduce", "--out", s(&out), "--max-epochs", "1"]);
        fails_with(&o, "did not write");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "mine");
        std::fs::remove_file(&path).unwrap();
    }
    let listing: Vec<_> = walk(&out);
    assert_eq!(
        listing,
        vec!["cutting", "cutting/data"],
        "nothing was written"
    );
}

fn walk(dir: &std::path::Path) -> Vec<String> {
    let mut names = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let e = e.unwrap();
        let name = e.file_name().to_string_lossy().into_owned();
        if e.file_type().unwrap().is_dir() {
            names.push(name.clone());
            names.extend(walk(&e.path()).into_iter().map(|n| format!("{name}/{n}")));
        } else {
            names.push(name);
        }
    }
    names.sort();
    names
}
