//! Renders: sizes, masks, boxes, labels, determinism, PNG, and the visual cues of docs/environments.md §8.

mod common;

use common::{env, get, ok, set, tasks};
use glam::Vec3;
use vispred_core::{GroundSkill, ObjectId, Observation, SkillOutcome, Split, State};
use vispred_sim::{ENV_NAMES, SimEnvironment, render};

/// A few states per environment: test initial states and the states after some skills.
fn sample_states(e: &dyn SimEnvironment) -> Vec<State> {
    let mut out: Vec<State> = tasks(e, Split::Test, 3, 4).into_iter().map(|t| t.init).collect();
    out.extend(tasks(e, Split::Train, 2, 4).into_iter().map(|t| t.init));
    out
}

fn mask_value(obs: &Observation, col: u32, row: u32) -> u16 {
    obs.mask[(row * obs.width + col) as usize]
}

fn pixel(obs: &Observation, col: u32, row: u32) -> [u8; 3] {
    let i = ((row * obs.width + col) * 3) as usize;
    [obs.rgb[i], obs.rgb[i + 1], obs.rgb[i + 2]]
}

/// Mean colour of an object's mask pixels.
fn mean_colour(obs: &Observation, obj: ObjectId) -> [f64; 3] {
    let mut sum = [0.0f64; 3];
    let mut n = 0.0f64;
    for (i, &m) in obs.mask.iter().enumerate() {
        if m == obj.0 as u16 + 1 {
            for (c, total) in sum.iter_mut().enumerate() {
                *total += f64::from(obs.rgb[i * 3 + c]);
            }
            n += 1.0;
        }
    }
    sum.map(|s| s / n.max(1.0))
}

#[test]
fn render_sizes_match_the_spec() {
    for name in ENV_NAMES {
        let e = env(name);
        let obs = e.render(&tasks(e.as_ref(), Split::Test, 1, 1)[0].init).unwrap();
        let want = if name == "coffee" { 1200 } else { 800 };
        assert_eq!((obs.width, obs.height), (want, 900), "{name}");
        assert_eq!(obs.rgb.len(), (want * 900 * 3) as usize);
        assert_eq!(obs.labelled.len(), obs.rgb.len());
        assert_eq!(obs.mask.len(), (want * 900) as usize);
    }
}

#[test]
fn masks_name_objects_and_boxes_come_from_masks() {
    for name in ENV_NAMES {
        let e = env(name);
        for s in sample_states(e.as_ref()) {
            let obs = e.render(&s).unwrap();
            let n = s.objects.len();
            assert!(obs.mask.iter().all(|&m| (m as usize) <= n), "{name}: mask value past the objects");
            assert_eq!(obs.bboxes.len(), n);
            for (id, o) in s.objects.iter() {
                let rows_cols: Vec<(u32, u32)> = (0..obs.height)
                    .flat_map(|r| (0..obs.width).map(move |c| (r, c)))
                    .filter(|&(r, c)| mask_value(&obs, c, r) == id.0 as u16 + 1)
                    .collect();
                let Some(b) = obs.bboxes[id.index()] else {
                    assert!(rows_cols.is_empty(), "{name}: {} has pixels but no box", o.name);
                    continue;
                };
                let left = rows_cols.iter().map(|p| p.1).min().unwrap();
                let right = rows_cols.iter().map(|p| p.1).max().unwrap();
                let top = rows_cols.iter().map(|p| p.0).min().unwrap();
                let bottom = rows_cols.iter().map(|p| p.0).max().unwrap();
                assert_eq!(
                    (b.left, b.right, b.upper, b.lower),
                    (left, right, 899 - top, 899 - bottom),
                    "{name} {}",
                    o.name
                );
                assert!(b.upper >= b.lower);
            }
            // The robot, and every object the reference always shows, are in view.
            let robot = s.objects.iter().find(|(_, o)| s.types.name(o.ty) == "robot").unwrap().0;
            assert!(obs.bboxes[robot.index()].is_some(), "{name}: robot not in view");
        }
    }
}

#[test]
fn every_label_sits_on_its_own_mask_and_is_drawn() {
    for name in ENV_NAMES {
        let e = env(name);
        for s in sample_states(e.as_ref()) {
            let r = e.render_labelled(&s);
            let obs = &r.observation;
            let in_view = obs.bboxes.iter().filter(|b| b.is_some()).count();
            assert_eq!(r.labels.len(), in_view, "{name}: every object in view is labelled");
            for l in &r.labels {
                let obj = s.objects.object(ObjectId(u32::from(l.mask_value) - 1));
                assert_eq!(l.text, obj.name, "{name}: labels are the objects' names, as in PDDL and questions");
                assert_eq!(mask_value(obs, l.anchor.0, l.anchor.1), l.mask_value, "{name}: {} off its mask", obj.name);
                let (x, y, w, h) = l.rect;
                assert!(w > 0 && h > 0, "{name}: {} label outside the image", obj.name);
                let changed = (y..y + h)
                    .flat_map(|row| (x..x + w).map(move |col| (row, col)))
                    .filter(|&(row, col)| {
                        let i = ((row * obs.width + col) * 3) as usize;
                        obs.labelled[i..i + 3] != obs.rgb[i..i + 3]
                    })
                    .count();
                assert!(changed as u32 > w * h / 2, "{name}: {} label not drawn", obj.name);
            }
        }
    }
}

#[test]
fn same_seed_same_tasks_and_byte_identical_renders() {
    for name in ENV_NAMES {
        let (a, b) = (env(name), env(name));
        let (ta, tb) = (tasks(a.as_ref(), Split::Test, 10, 3), tasks(b.as_ref(), Split::Test, 10, 3));
        for (x, y) in ta.iter().zip(&tb) {
            assert_eq!(x.init.fingerprint(), y.init.fingerprint(), "{name}");
            assert_eq!(x.goal, y.goal);
        }
        let other = tasks(a.as_ref(), Split::Test, 10, 4);
        assert!(ta.iter().zip(&other).any(|(x, y)| x.init.fingerprint() != y.init.fingerprint()), "{name}");
        let (ra, rb) = (a.render(&ta[0].init).unwrap(), b.render(&tb[0].init).unwrap());
        assert!(ra.rgb == rb.rgb && ra.labelled == rb.labelled && ra.mask == rb.mask, "{name}: renders differ");
        assert_eq!(render::png_bytes(&ra, true).unwrap(), render::png_bytes(&rb, true).unwrap());
    }
}

#[test]
fn test_tasks_draw_from_seed_plus_10000() {
    // With the same counts for both splits, test tasks of seed s are train tasks of s + 10000.
    let e = common::env_with("coffee", &["env.train_objects=[2,3]", "env.test_objects=[2,3]"]);
    let (test, train) = (tasks(e.as_ref(), Split::Test, 5, 7), tasks(e.as_ref(), Split::Train, 5, 10_007));
    for (a, b) in test.iter().zip(&train) {
        assert_eq!(a.init.fingerprint(), b.init.fingerprint());
    }
}

#[test]
fn observe_fills_the_bbox_features() {
    for name in ENV_NAMES {
        let e = env(name);
        let s = &tasks(e.as_ref(), Split::Test, 1, 2)[0].init;
        let o = e.observe(s).unwrap();
        let obs = o.observation.clone().unwrap();
        for (id, _) in s.objects.iter() {
            let b = obs.bboxes[id.index()].unwrap_or_default();
            let f = |n| o.get_visible(id, n).unwrap();
            assert_eq!(
                [f("bbox_left"), f("bbox_right"), f("bbox_upper"), f("bbox_lower")],
                [b.left, b.right, b.upper, b.lower].map(f64::from),
                "{name}"
            );
        }
        // A skill's successor has no stale render: bbox features are cleared until observed.
        let SkillOutcome::Success(n) = e.execute(&o, &first_success(e.as_ref(), &o)).unwrap() else { unreachable!() };
        assert!(n.observation.is_none(), "{name}");
        let robot = n.objects.get("robby").unwrap();
        assert_eq!(n.get(robot, "bbox_right").unwrap(), 0.0, "{name}");
    }
}

/// Some ground skill that succeeds from `s`.
fn first_success(e: &dyn SimEnvironment, s: &State) -> GroundSkill {
    let objects: Vec<ObjectId> = s.objects.iter().map(|(id, _)| id).collect();
    for spec in e.skills() {
        let domains: Vec<Vec<ObjectId>> = spec
            .params
            .iter()
            .map(|&t| objects.iter().copied().filter(|&o| s.types.is_subtype(s.objects.object(o).ty, t)).collect())
            .collect();
        let mut idx = vec![0usize; domains.len()];
        loop {
            let args: Vec<ObjectId> = idx.iter().zip(&domains).map(|(&i, d)| d[i]).collect();
            let g = GroundSkill::new(spec.name.clone(), &args);
            if matches!(e.execute(s, &g), Ok(SkillOutcome::Success(_))) {
                return g;
            }
            // Next argument tuple, odometer style.
            let Some(k) = (0..idx.len()).rev().find(|&k| idx[k] + 1 < domains[k].len()) else { break };
            idx[k] += 1;
            idx[k + 1..].iter_mut().for_each(|i| *i = 0);
        }
    }
    panic!("no skill succeeds");
}

#[test]
fn png_output_has_the_image_size() {
    let e = env("coffee");
    let obs = e.render(&tasks(e.as_ref(), Split::Test, 1, 1)[0].init).unwrap();
    let bytes = render::png_bytes(&obs, true).unwrap();
    let img = image::load_from_memory(&bytes).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (1200, 900));
    assert_eq!(img.as_raw(), &obs.labelled);
    let path = std::env::temp_dir().join(format!("vispred-sim-test-{}.png", std::process::id()));
    render::save_png(&obs, false, &path).unwrap();
    assert_eq!(image::open(&path).unwrap().to_rgb8().as_raw(), &obs.rgb);
    std::fs::remove_file(path).ok();
}

/// Robot pixels just left and right of an object's mask, across its middle row.
fn flanked_by_robot(obs: &Observation, obj: ObjectId, robot: ObjectId) -> bool {
    let Some(b) = obs.bboxes[obj.index()] else { return false };
    let row = obs.height - 1 - (b.upper + b.lower) / 2;
    let near =
        |range: std::ops::RangeInclusive<u32>| range.into_iter().any(|c| mask_value(obs, c, row) == robot.0 as u16 + 1);
    near(b.left.saturating_sub(4)..=b.left) && near(b.right..=(b.right + 4).min(obs.width - 1))
}

#[test]
fn a_held_block_hangs_between_the_fingers() {
    for name in ["cover", "blocks", "balance"] {
        let e = env(name);
        let s = tasks(e.as_ref(), Split::Test, 1, 5).remove(0).init;
        let (block, held) = if name == "cover" {
            ("block0".to_string(), ok(e.as_ref(), &s, "Pick", &["block0"]))
        } else {
            let top =
                (0..).map(|i| format!("block{i}")).find(|b| common::holds(e.as_ref(), &s, "Clear", &[b])).unwrap();
            let held = ok(e.as_ref(), &s, "Pick", &["robby", &top]);
            (top, held)
        };
        let b = held.objects.get(&block).unwrap();
        let robot = held.objects.get("robby").unwrap();
        assert!(flanked_by_robot(&e.render(&held).unwrap(), b, robot), "{name}: {block} not between the fingers");
        assert!(!flanked_by_robot(&e.render(&s).unwrap(), b, robot), "{name}: {block} flanked before the pick");
    }
}

#[test]
fn open_and_closed_fingers_differ_in_width() {
    let e = env("blocks");
    let open = tasks(e.as_ref(), Split::Test, 1, 1).remove(0).init;
    let mut closed = open.clone();
    set(&mut closed, "robby", "fingers", 0.0);
    let cam = e.view().camera();
    let ee = Vec3::new(1.35, 0.75, 0.7);
    let (_, row) = cam.project(ee).unwrap();
    let robot = open.objects.get("robby").unwrap().0 as u16 + 1;
    let width = |s: &State| {
        let obs = e.render(s).unwrap();
        let cols: Vec<u32> = (0..obs.width).filter(|&c| mask_value(&obs, c, row as u32) == robot).collect();
        cols.last().unwrap() - cols.first().unwrap()
    };
    let (wo, wc) = (width(&open), width(&closed));
    assert!(wo > wc + 20, "open {wo} px vs closed {wc} px");
}

#[test]
fn a_covered_target_disappears_under_its_block() {
    let e = env("cover");
    let s = tasks(e.as_ref(), Split::Test, 1, 1).remove(0).init;
    let t = s.objects.get("target0").unwrap();
    assert!(e.render(&s).unwrap().bboxes[t.index()].is_some());
    let s = ok(e.as_ref(), &s, "Pick", &["block0"]);
    let s = ok(e.as_ref(), &s, "Place", &["block0", "target0"]);
    assert!(e.render(&s).unwrap().bboxes[t.index()].is_none());
}

#[test]
fn heaviness_shows_as_red_or_green_and_targets_are_blue() {
    let e = env("cover-heavy");
    let t = tasks(e.as_ref(), Split::Test, 1, 1).remove(0);
    let mut s = t.init;
    set(&mut s, "block0", "is_heavy", 1.0);
    set(&mut s, "block1", "is_heavy", 0.0);
    let obs = e.render(&s).unwrap();
    let c0 = mean_colour(&obs, s.objects.get("block0").unwrap());
    let c1 = mean_colour(&obs, s.objects.get("block1").unwrap());
    let ct = mean_colour(&obs, s.objects.get("target0").unwrap());
    assert!(c0[0] > 2.0 * c0[1] && c0[0] > 2.0 * c0[2], "heavy block {c0:?} is not red");
    assert!(c1[1] > 2.0 * c1[0] && c1[1] > 2.0 * c1[2], "light block {c1:?} is not green");
    assert!(ct[2] > 2.0 * ct[0] && ct[2] > 2.0 * ct[1], "target {ct:?} is not blue");
}

#[test]
fn blocks_show_their_colours() {
    let e = env("blocks");
    let s = tasks(e.as_ref(), Split::Test, 1, 3).remove(0).init;
    let obs = e.render(&s).unwrap();
    for i in 0..s.objects.len() - 2 {
        let b = format!("block{i}");
        let want = [get(&s, &b, "color_r"), get(&s, &b, "color_g"), get(&s, &b, "color_b")];
        let got = mean_colour(&obs, s.objects.get(&b).unwrap());
        let argmax = |c: [f64; 3]| (0..3).max_by(|&x, &y| c[x].total_cmp(&c[y])).unwrap();
        let spread = want.iter().cloned().fold(f64::MIN, f64::max) - want.iter().cloned().fold(f64::MAX, f64::min);
        if spread > 0.2 {
            assert_eq!(argmax(got), argmax(want), "{b}: drawn {got:?}, colour {want:?}");
        }
    }
}

#[test]
fn coffee_shows_button_liquid_and_handle() {
    let e = env("coffee");
    let s = tasks(e.as_ref(), Split::Test, 20, 1).into_iter().find(|t| t.init.objects.len() == 6).unwrap().init;
    let cam = e.view().camera();
    let (bx, by) = cam.project(Vec3::new(0.98, 1.356, 0.46)).unwrap();
    let button = |s: &State| pixel(&e.render(s).unwrap(), bx as u32, by as u32);
    let mut s0 = s.clone();
    set(&mut s0, "jug", "rot", 0.0);
    let placed = ok(
        e.as_ref(),
        &ok(e.as_ref(), &s0, "PickJug", &["robby", "jug"]),
        "PlaceJugInMachine",
        &["robby", "jug", "coffee_machine"],
    );
    let on = ok(e.as_ref(), &placed, "TurnMachineOn", &["robby", "coffee_machine"]);
    let (off_px, on_px) = (button(&placed), button(&on));
    assert!(off_px[0] > off_px[1] + 60, "off button {off_px:?} is not red");
    assert!(on_px[1] > on_px[0] + 60, "on button {on_px:?} is not green");
    // A filled jug is darker (coffee shows through the glass).
    let jug = s.objects.get("jug").unwrap();
    let (empty, full) = (mean_colour(&e.render(&placed).unwrap(), jug), mean_colour(&e.render(&on).unwrap(), jug));
    assert!(full[1] + full[2] + 40.0 < empty[1] + empty[2], "filled jug {full:?} vs empty {empty:?}");
    // A filled cup shows dark liquid inside its rim.
    let held = ok(e.as_ref(), &on, "PickJug", &["robby", "jug"]);
    let poured = ok(e.as_ref(), &held, "Pour", &["robby", "jug", "cup1"]);
    let (cx, cy) = cam
        .project(Vec3::new(
            get(&s, "cup1", "x") as f32,
            get(&s, "cup1", "y") as f32,
            0.2 + 0.7 * get(&s, "cup1", "capacity_liquid") as f32,
        ))
        .unwrap();
    let dark = |s: &State| {
        let p = pixel(&e.render(s).unwrap(), cx as u32, cy as u32);
        p[2] < 20 && p[0] > p[2] + 25
    };
    assert!(!dark(&held) && dark(&poured), "liquid not visible in cup1");
    // The handle points towards the robot (image left) when upright, away when rotated.
    let centroid_x = |s: &State| {
        let obs = e.render(s).unwrap();
        let cols: Vec<f64> = (0..obs.mask.len())
            .filter(|&i| obs.mask[i] == jug.0 as u16 + 1)
            .map(|i| (i as u32 % obs.width) as f64)
            .collect();
        cols.iter().sum::<f64>() / cols.len() as f64
    };
    let mut rotated = s.clone();
    set(&mut rotated, "jug", "rot", 2.0 * std::f64::consts::PI / 3.0);
    let (jx, _) = cam.project(Vec3::new(get(&s, "jug", "x") as f32, get(&s, "jug", "y") as f32, 0.24)).unwrap();
    let (up, rot) = (centroid_x(&s0) - jx, centroid_x(&rotated) - jx);
    assert!(up < -2.0 && rot > 2.0, "handle offsets: upright {up:.1} px, rotated {rot:.1} px");
}

#[test]
fn balance_plates_are_left_and_right_of_the_button() {
    let e = env("balance");
    for t in tasks(e.as_ref(), Split::Test, 10, 2) {
        let s = &t.init;
        let obs = e.render(s).unwrap();
        let centre = |o: ObjectId| obs.bboxes[o.index()].map(|b| f64::from(b.left + b.right) / 2.0);
        let button = centre(s.objects.get("mac").unwrap()).unwrap();
        for i in 0..s.objects.len() - 4 {
            let b = format!("block{i}");
            let Some(x) = centre(s.objects.get(&b).unwrap()) else { continue };
            if common::holds(e.as_ref(), s, "OnPlate", &[&b, "plate1"]) {
                assert!(x < button, "{b} on plate1 is right of the button");
            } else {
                assert!(x > button, "{b} on plate3 is left of the button");
            }
        }
    }
}
