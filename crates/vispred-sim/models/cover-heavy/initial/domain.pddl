; Cover Heavy, the paper's initial model Ψ0/Ω0: the same as Cover's (no IsLight), so the
; learner must discover heaviness from colour.
(define (domain cover-heavy-initial)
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
