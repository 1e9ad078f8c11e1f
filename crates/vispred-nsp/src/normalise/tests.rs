use super::*;

fn norm(src: &str) -> String {
    normalise(src).unwrap_or_else(|e| panic!("{src:?}: {e:?}")).text
}

fn problems(src: &str) -> Vec<SourceProblem> {
    normalise(src).expect_err(src)
}

#[test]
fn is_none_and_is_not() {
    assert_eq!(norm("if x is None:\n"), "if x == None:\n");
    assert_eq!(norm("ok = a.b is not None\n"), "ok = a.b != None\n");
    assert_eq!(norm("s = 'x is None'\n"), "s = 'x is None'\n");
}

#[test]
fn power_operator_respects_precedence() {
    assert_eq!(norm("y = x ** 2\n"), "y = pow(x, 2)\n");
    assert_eq!(norm("y = -x**2\n"), "y = -pow(x, 2)\n");
    assert_eq!(norm("y = 2 ** -1\n"), "y = pow(2, -1)\n");
    assert_eq!(norm("y = a ** b ** c\n"), "y = pow(a, pow(b, c))\n");
    assert_eq!(
        norm("d = (s.get(a, 'x') - 1) ** 2 + f(b)[0] ** 0.5\n"),
        "d = pow((s.get(a, 'x') - 1), 2) + pow(f(b)[0], 0.5)\n"
    );
    assert_eq!(norm("y = m.sqrt(x) ** 2 * 3\n"), "y = pow(m.sqrt(x), 2) * 3\n");
    assert_eq!(norm("f(**kwargs)\n"), "f(**kwargs)\n");
}

#[test]
fn chained_comparisons_become_conjunctions() {
    assert_eq!(norm("ok = 0 < x < 1\n"), "ok = (0 < x and x < 1)\n");
    assert_eq!(norm("if not a <= f(b) <= c:\n"), "if not (a <= f(b) and f(b) <= c):\n");
    assert_eq!(norm("return lo < x <= hi and y > 0\n"), "return (lo < x and x <= hi) and y > 0\n");
    assert_eq!(norm("v = [o for o in os if 0 < g(o) < 1]\n"), "v = [o for o in os if (0 < g(o) and g(o) < 1)]\n");
    assert_eq!(norm("f(a < b, c < d)\n"), "f(a < b, c < d)\n");
    assert_eq!(norm("for x in xs:\n    pass\n"), "for x in xs:\n    pass\n");
    assert_eq!(norm("t = a in b in c\n"), "t = (a in b and b in c)\n");
    assert_eq!(norm("t = a not in b < c\n"), "t = (a not in b and b < c)\n");
}

#[test]
fn chain_with_nested_chain_and_multiline_operand_keeps_lines() {
    let src = "x = (a < f(b < c < d) < e)\ny = (0 < g(\n    1) < 2)\n";
    let out = norm(src);
    assert_eq!(out.lines().count(), src.lines().count());
    assert!(out.starts_with("x = ((a < f((b < c and c < d)) and f((b < c and c < d)) < e))\n"), "{out}");
    assert!(out.contains("g(\n    1) and g(     1) < 2"), "{out}");
}

#[test]
fn generator_arguments_become_lists() {
    assert_eq!(norm("any(x > 0 for x in xs)\n"), "any([x > 0 for x in xs])\n");
    assert_eq!(norm("max((f(o) for o in os), key=g)\n"), "max([f(o) for o in os], key=g)\n");
    assert_eq!(norm("sum([x for x in xs])\n"), "sum([x for x in xs])\n");
}

#[test]
fn imports_are_dropped_or_rewritten_keeping_lines() {
    let src =
        "from typing import Sequence, Set\nimport math\nfrom math import sqrt, pi as PI\nimport math as m\nx = 1\n";
    assert_eq!(norm(src), "\n\nsqrt = math.sqrt; PI = math.pi\nm = math\nx = 1\n");
    let multi = "from typing import (\n    List,\n    Sequence,\n)\nx = 1\n";
    assert_eq!(norm(multi), "\n\n\n\nx = 1\n");
    assert_eq!(norm("from predicators.structs import Object, State\n"), "\n");
    assert_eq!(norm("import math; x = 1\n"), "x = 1\n");
}

#[test]
fn typing_prefixes_and_optional() {
    assert_eq!(
        norm("def f(o: typing.Sequence[Object]) -> Optional[bool]:\n"),
        "def f(o: Sequence[Object]) -> None | bool:\n"
    );
}

#[test]
fn assert_becomes_fail() {
    assert_eq!(norm("    assert len(objects) == 2\n"), "    if not ( len(objects) == 2): fail(\"assertion failed\")\n");
    assert_eq!(norm("assert x, \"bad\"\n"), "if not ( x): fail( \"bad\")\n");
}

#[test]
fn unsupported_constructs_are_reported_with_positions() {
    let p = problems("def holds(state, objects):\n    while True:\n        pass\n");
    assert_eq!((p[0].line, p[0].col), (2, 5));
    assert!(p[0].message.contains("while") && p[0].suggestion.as_ref().unwrap().contains("for _ in range"));
    let p = problems("import numpy as np\ntry:\n    x = 1\nexcept:\n    pass\n");
    assert_eq!(p.iter().map(|p| (p.line, p.col)).collect::<Vec<_>>(), vec![(1, 1), (2, 1), (4, 1)]);
    assert!(p[0].message.contains("numpy"));
    let p = problems("s = f\"{x:.2f}\"\n");
    assert_eq!((p[0].line, p[0].col), (1, 9));
    assert!(problems("s = '%.2f' % x\n")[0].message.contains("precision"));
    assert!(problems("s = '{:.3f}'.format(x)\n")[0].message.contains("precision"));
    assert!(problems("if (n := 3) > 2:\n    pass\n")[0].message.contains(":="));
    assert!(problems("class A:\n    pass\n")[0].message.contains("class"));
    assert!(problems("x = 'abc\n")[0].message.contains("unterminated"));
}

#[test]
fn untouched_source_reports_no_rewritten_lines() {
    let src = "def holds(state, objects):\n    return state.get(objects[0], 'x') > 0.5\n";
    let n = normalise(src).unwrap();
    assert_eq!(n.text, src);
    assert!(n.rewritten_lines.is_empty());
    assert_eq!(normalise("x = 1\ny = a ** 2\n").unwrap().rewritten_lines, vec![2]);
}

#[test]
fn one_element_target_tuples_get_parentheses() {
    assert_eq!(norm("    robot, = objects\n"), "    (robot,) = objects\n");
    assert_eq!(norm("a, b = objects\nx = f(a, b)\n"), "a, b = objects\nx = f(a, b)\n");
}

#[test]
fn indenting_tabs_become_four_spaces_and_other_tabs_stay() {
    let n = normalise("def f(x):\n\tif x:\n\t    return 'a\\tb'\n    return 1\n").unwrap();
    assert_eq!(n.text, "def f(x):\n    if x:\n        return 'a\\tb'\n    return 1\n");
    assert_eq!(n.rewritten_lines, vec![2, 3]);
}
