//! `vispred validate`: simulate a plan on the lifted model.

use vispred_plan::plan::parse_plan;
use vispred_plan::validate::{plan_cost, validate};

use super::files::{read_pddl, read_text};
use crate::cli::ValidateArgs;
use crate::exit::Exit;

pub fn run(args: &ValidateArgs) -> Result<u8, Exit> {
    let (domain, problem) = read_pddl(&args.domain, &args.problem)?;
    let text = read_text(&args.plan, vispred_core::input::Cap::PLAN)?;
    let steps = parse_plan(&text, &args.plan.display().to_string(), &domain, &problem)?;
    match validate(&domain, &problem, &steps) {
        Ok(n) => {
            let cost = plan_cost(&domain, &problem, &steps)?;
            let kind = if problem.metric { "total-cost" } else { "unit cost" };
            println!("plan valid: {n} steps, cost {cost} ({kind})");
            Ok(0)
        }
        Err(why) => {
            println!("plan invalid: {why}");
            Ok(1)
        }
    }
}
