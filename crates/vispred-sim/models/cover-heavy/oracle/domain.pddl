; Cover Heavy, oracle model (docs/environments.md §3): Cover's oracle with IsLight(?b) on Pick. IsLight is
; static, so a goal naming a heavy block is unreachable even in the delete relaxation: that
; proof is what makes an impossible task count as solved.
(define (domain cover-heavy)
  (:requirements :strips :typing)
  (:types robot table block target)
  (:predicates
    (IsBlock ?b - block)
    (IsTarget ?t - target)
    (IsLight ?b - block)
    (Covers ?b - block ?t - target)
    (HandEmpty)
    (Holding ?b - block))

  ;; vispred: skill Pick ?b
  (:action Pick
    :parameters (?b - block)
    :precondition (and (IsBlock ?b) (IsLight ?b) (HandEmpty))
    :effect (and (Holding ?b) (not (HandEmpty))))

  ;; vispred: skill Place ?b ?t
  (:action Place
    :parameters (?b - block ?t - target)
    :precondition (and (IsBlock ?b) (IsTarget ?t) (Holding ?b))
    :effect (and (HandEmpty) (Covers ?b ?t) (not (Holding ?b)))))
