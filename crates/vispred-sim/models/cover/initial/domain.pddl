; Cover, the paper's initial model Ψ0/Ω0 (appendix "Additional Environment Details"): only the
; goal predicate Covers; Pick has no preconditions or effects, Place only adds Covers.
(define (domain cover-initial)
  (:requirements :strips :typing)
  (:types robot table block target)
  (:predicates
    (Covers ?b - block ?t - target))

  ;; vispred: skill Pick ?b
  (:action Pick
    :parameters (?b - block)
    :precondition ()
    :effect (and))

  ;; vispred: skill Place ?b ?t
  (:action Place
    :parameters (?b - block ?t - target)
    :precondition ()
    :effect (and (Covers ?b ?t))))
