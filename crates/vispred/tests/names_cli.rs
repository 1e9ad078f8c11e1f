//! One name per object: the label `vispred render` draws for an object is its PDDL name, the
//! legend (`<image>.labels.json` and the printed table) says so, and `vispred predicate eval`
//! shows each atom with the questions behind it, in the same names.

mod common;

use common::{temp_dir, text, vispred};

#[test]
fn render_writes_a_legend_whose_labels_are_the_objects_names() {
    let cache = temp_dir("c");
    let dir = temp_dir("names-render");
    for (env, must) in [("balance", &["robby", "plate1", "plate3", "mac"][..]), ("coffee", &["jug", "cup0"][..])] {
        let png = dir.join(format!("{env}.png"));
        let o = vispred(&["render", "--env", env, "--task", "0", "--out", png.to_str().unwrap()], &cache);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        let legend = dir.join(format!("{env}.labels.json"));
        let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&legend).unwrap()).unwrap();
        assert_eq!(json["image"], format!("{env}.png"));
        let labels = json["labels"].as_array().unwrap();
        assert!(!labels.is_empty());
        for l in labels {
            assert_eq!(l["label"], l["object"], "{env}: the label drawn is the object's name: {l}");
            let b = &l["box"];
            assert!(b["right"].as_u64() >= b["left"].as_u64() && b["upper"].as_u64() >= b["lower"].as_u64(), "{l}");
            assert!(l["type"].as_str().is_some_and(|t| !t.is_empty()));
        }
        let stdout = String::from_utf8_lossy(&o.stdout);
        for name in must {
            assert!(labels.iter().any(|l| l["label"] == *name), "{env}: {name} is labelled: {json}");
            assert!(stdout.lines().any(|l| l.split_whitespace().take(2).eq([*name, *name])), "{env}: {stdout}");
        }
        assert!(stdout.contains(&format!("legend: {}", legend.display())), "{stdout}");
    }
}

const ON: &str = r#"# OnTopOf(?a: block, ?b: block) — ?a is directly on ?b
def holds(state, objects):
    a, b = objects
    if a == b:
        return False
    return state.evaluate_simple_assertion(f"{a.id_name} is directly on top of {b.id_name}", state.crop_to_objects([a, b]))
"#;

/// Blocks used to draw `block0` as 3 and ask about "block3": an atom `(OnTopOf block1 block0)`
/// came from the question "block4 is directly on top of block3". Now the atom's objects are
/// the question's.
#[test]
fn predicate_eval_shows_each_atom_with_the_question_behind_it_in_the_same_names() {
    let cache = temp_dir("c");
    let dir = temp_dir("names-eval");
    let prog = dir.join("OnTopOf.star");
    std::fs::write(&prog, ON).unwrap();
    let o = vispred(&["predicate", "eval", prog.to_str().unwrap(), "--env", "blocks", "--task", "0"], &cache);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    let lines: Vec<&str> = out.lines().collect();
    let mut atoms = 0;
    for (i, l) in lines.iter().enumerate() {
        let Some(args) = l.trim().strip_prefix("(OnTopOf ").and_then(|r| r.strip_suffix(')')) else { continue };
        let (a, b) = args.split_once(' ').unwrap();
        let asked = lines[i + 1].trim();
        assert_eq!(asked, format!("asked \"{a} is directly on top of {b}\" -> true"), "{out}");
        atoms += 1;
    }
    assert!(atoms > 0, "some block is on another in the task:\n{out}");
    let q = lines.iter().find(|l| l.contains("is directly on top of") && l.contains("; asked for (OnTopOf ")).unwrap();
    let (text_part, origin) = q.split_once("; asked for ").unwrap();
    let (a, b) = origin.trim_start_matches("(OnTopOf ").trim_end_matches(')').split_once(' ').unwrap();
    assert!(text_part.contains(&format!("\"{a} is directly on top of {b}\"")), "{q}");
}
