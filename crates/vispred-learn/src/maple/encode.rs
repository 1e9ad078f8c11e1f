//! MAPLE's input encoding (docs/design.md §8): the visible features of every object of the training
//! tasks in a fixed order (zeros where a task lacks the object), a one-hot of the goal among
//! the training tasks' distinct goals, and a one-hot of the ground skill among all groundings
//! of the skills over the training objects. Objects are matched across tasks by name and
//! type. The goal one-hot is why MAPLE cannot take a goal it has not trained on: such a goal
//! has no entry, and is encoded as no hot goal at all.

use serde::{Deserialize, Serialize};
use vispred_core::{GroundAtom, GroundSkill, ObjectId, PredicateTable, SkillSpec, State, Task, TypeTable};

/// An object slot of the dense input.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
struct Slot {
    name: String,
    ty: String,
    /// The visible features of its type, in the type's order.
    features: Vec<String>,
}

/// A ground skill over training objects (by name).
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct OptionKey {
    pub skill: String,
    pub args: Vec<String>,
}

/// The fixed vocabulary of the network's inputs.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Encoder {
    slots: Vec<Slot>,
    goals: Vec<String>,
    options: Vec<OptionKey>,
}

impl Encoder {
    /// The vocabulary of `tasks` (the training tasks) and the environment's skills.
    pub fn new(types: &TypeTable, skills: &[SkillSpec], preds: &PredicateTable, tasks: &[Task]) -> Self {
        let mut objects: Vec<(String, String)> = Vec::new();
        let mut goals: Vec<String> = Vec::new();
        for task in tasks {
            for (_, o) in task.init.objects.iter() {
                objects.push((o.name.clone(), types.name(o.ty).to_string()));
            }
            goals.push(goal_key(&task.goal, preds, &task.init));
        }
        objects.sort();
        objects.dedup();
        goals.sort();
        goals.dedup();
        let slots = objects
            .iter()
            .map(|(name, ty)| {
                let t = types.get(ty).expect("the object's type is the environment's");
                let features = types.ty(t).features.iter().filter(|f| f.visible).map(|f| f.name.clone()).collect();
                Slot { name: name.clone(), ty: ty.clone(), features }
            })
            .collect();
        let mut options = Vec::new();
        for skill in skills {
            let candidates: Vec<Vec<&str>> = skill
                .params
                .iter()
                .map(|&p| {
                    objects
                        .iter()
                        .filter(|(_, ty)| types.get(ty).is_some_and(|t| types.is_subtype(t, p)))
                        .map(|(n, _)| n.as_str())
                        .collect()
                })
                .collect();
            let mut tuple = Vec::new();
            groundings(&candidates, &mut tuple, &mut |args| {
                options
                    .push(OptionKey { skill: skill.name.clone(), args: args.iter().map(|s| s.to_string()).collect() })
            });
        }
        Encoder { slots, goals, options }
    }

    pub fn n_dense(&self) -> usize {
        self.slots.iter().map(|s| s.features.len()).sum()
    }

    /// Hot inputs: the goals, then the options.
    pub fn n_hot(&self) -> usize {
        self.goals.len() + self.options.len()
    }

    pub fn num_goals(&self) -> usize {
        self.goals.len()
    }

    pub fn options(&self) -> &[OptionKey] {
        &self.options
    }

    /// The dense input of `state`: its visible features, slot by slot.
    pub fn dense(&self, state: &State) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.n_dense());
        for slot in &self.slots {
            match find(state, &slot.name, &slot.ty) {
                Some(id) => {
                    out.extend(slot.features.iter().map(|f| state.get_visible(id, f).expect("a visible feature")))
                }
                None => out.extend(std::iter::repeat_n(0.0, slot.features.len())),
            }
        }
        out
    }

    /// The hot index of a task's goal, if it is one of the training goals.
    pub fn goal(&self, goal: &[GroundAtom], preds: &PredicateTable, state: &State) -> Option<usize> {
        self.goals.binary_search(&goal_key(goal, preds, state)).ok()
    }

    /// The options whose objects are all in `state`: every one may be tried (MAPLE's operators
    /// have no preconditions).
    pub fn options_in(&self, state: &State) -> Vec<usize> {
        (0..self.options.len())
            .filter(|&o| {
                let key = &self.options[o];
                key.args.iter().all(|a| state.objects.get(a).is_some())
            })
            .collect()
    }

    /// Option `o` as a skill on `state`'s objects.
    pub fn ground(&self, state: &State, o: usize) -> GroundSkill {
        let key = &self.options[o];
        let args: Vec<ObjectId> =
            key.args.iter().map(|a| state.objects.get(a).expect("an option of this state")).collect();
        GroundSkill::new(key.skill.clone(), &args)
    }
}

/// The object called `name` of type `ty` in `state`.
fn find(state: &State, name: &str, ty: &str) -> Option<ObjectId> {
    state.objects.get(name).filter(|&id| state.types.name(state.objects.object(id).ty) == ty)
}

/// A goal as text: its atoms with object names, sorted.
fn goal_key(goal: &[GroundAtom], preds: &PredicateTable, state: &State) -> String {
    let mut atoms: Vec<String> = goal.iter().map(|a| a.display(preds, &state.objects).to_string()).collect();
    atoms.sort();
    atoms.join(" ")
}

/// Calls `f` with every tuple of distinct objects, one from each candidate list, in order.
fn groundings<'a>(candidates: &[Vec<&'a str>], tuple: &mut Vec<&'a str>, f: &mut dyn FnMut(&[&'a str])) {
    let Some(first) = candidates.get(tuple.len()) else {
        f(tuple);
        return;
    };
    for &o in first {
        if !tuple.contains(&o) {
            tuple.push(o);
            groundings(candidates, tuple, f);
            tuple.pop();
        }
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use vispred_core::{Feature, Objects, Predicate, PredicateKind};

    use super::*;

    fn world() -> (Arc<TypeTable>, PredicateTable, Vec<SkillSpec>) {
        let mut t = TypeTable::new();
        let robot = t.add_with_features("robot", None, vec![Feature::visible("fingers")]).unwrap();
        let block = t.add_with_features("block", None, vec![Feature::visible("z"), Feature::hidden("mass")]).unwrap();
        let mut preds = PredicateTable::new();
        preds
            .add(Predicate {
                name: "Up".into(),
                params: vec![block],
                param_names: Vec::new(),
                kind: PredicateKind::Primitive,
            })
            .unwrap();
        let skills = vec![
            SkillSpec { name: "Pick".into(), params: vec![robot, block] },
            SkillSpec { name: "Stack".into(), params: vec![block, block] },
        ];
        (Arc::new(t), preds, skills)
    }

    fn task(types: &Arc<TypeTable>, blocks: &[&str], goal_block: usize) -> Task {
        let mut objects = Objects::new();
        objects.add("robby", types.get("robot").unwrap(), 0).unwrap();
        for (i, b) in blocks.iter().enumerate() {
            objects.add(b, types.get("block").unwrap(), i as u32 + 1).unwrap();
        }
        let mut init = State::zeros(types.clone(), Arc::new(objects));
        for (i, b) in blocks.iter().enumerate() {
            let id = init.objects.get(b).unwrap();
            init.set(id, "z", i as f64 + 0.5).unwrap();
            init.set(id, "mass", 9.0).unwrap();
        }
        let g = init.objects.get(blocks[goal_block]).unwrap();
        Task { goal: vec![GroundAtom::new(vispred_core::PredicateId(0), &[g])], init }
    }

    #[test]
    fn slots_goals_and_options_span_the_training_tasks() {
        let (types, preds, skills) = world();
        let tasks = [task(&types, &["a", "b"], 0), task(&types, &["a", "b", "c"], 2), task(&types, &["a", "b"], 0)];
        let enc = Encoder::new(&types, &skills, &preds, &tasks);
        // Slots a, b, c, robby: one visible feature each (the hidden mass is left out).
        assert_eq!(enc.n_dense(), 4);
        assert_eq!(enc.dense(&tasks[0].init), vec![0.5, 1.5, 0.0, 0.0]);
        assert_eq!(enc.dense(&tasks[1].init), vec![0.5, 1.5, 2.5, 0.0]);
        // Two distinct goals; Pick over 3 blocks, Stack over 6 ordered pairs.
        assert_eq!(enc.num_goals(), 2);
        assert_eq!(enc.options().len(), 3 + 6);
        assert_eq!(enc.n_hot(), 11);
        assert_eq!(enc.goal(&tasks[2].goal, &preds, &tasks[2].init), Some(0));
        let unseen = task(&types, &["a", "b"], 1);
        assert_eq!(enc.goal(&unseen.goal, &preds, &unseen.init), None);
        // A task with two blocks has the options over a and b only.
        let there: Vec<&OptionKey> = enc.options_in(&tasks[0].init).iter().map(|&o| &enc.options()[o]).collect();
        assert_eq!(there.len(), 2 + 2);
        assert!(there.iter().all(|k| !k.args.contains(&"c".to_string())));
        let o = enc.options_in(&tasks[0].init)[0];
        let g = enc.ground(&tasks[0].init, o);
        assert_eq!(g.name, "Pick");
        assert_eq!(g.args, vec![tasks[0].init.objects.get("robby").unwrap(), tasks[0].init.objects.get("a").unwrap()]);
    }
}
