; Blocks, the paper's initial model Ψ0/Ω0: the goal predicates On and OnTable, and operators
; without preconditions (the reference drops On/OnTable from the Pick preconditions on purpose).
(define (domain blocks-initial)
  (:requirements :strips :typing)
  (:types robot table block)
  (:predicates
    (On ?b - block ?o - block)
    (OnTable ?b - block))

  ;; vispred: skill Pick ?r ?b
  (:action PickFromTable
    :parameters (?b - block ?r - robot)
    :precondition ()
    :effect (and (not (OnTable ?b))))

  ;; vispred: skill PutOnTable ?r
  (:action PutOnTable
    :parameters (?b - block ?r - robot)
    :precondition ()
    :effect (and (OnTable ?b)))

  ;; vispred: skill Stack ?r ?o
  (:action Stack
    :parameters (?b - block ?o - block ?r - robot)
    :precondition ()
    :effect (and (On ?b ?o)))

  ;; vispred: skill Pick ?r ?b
  (:action Unstack
    :parameters (?b - block ?o - block ?r - robot)
    :precondition ()
    :effect (and (not (On ?b ?o)))))
