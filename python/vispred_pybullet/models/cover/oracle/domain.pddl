; Cover in PyBullet, oracle model: the reference's ground-truth NSRTs over its symbolic
; predicates, the same as vispred's kinematic Cover's (the features and the vocabulary are the
; same). Place's skill puts down whatever block is held; Holding(?b) makes that the block named.
(define (domain cover)
  (:requirements :strips :typing)
  (:types robot table block target)
  (:predicates
    (IsBlock ?b - block)
    (IsTarget ?t - target)
    (Covers ?b - block ?t - target)
    (HandEmpty)
    (Holding ?b - block))

  ;; vispred: skill Pick ?b
  (:action Pick
    :parameters (?b - block)
    :precondition (and (IsBlock ?b) (HandEmpty))
    :effect (and (Holding ?b) (not (HandEmpty))))

  ;; vispred: skill Place ?b ?t
  (:action Place
    :parameters (?b - block ?t - target)
    :precondition (and (IsBlock ?b) (IsTarget ?t) (Holding ?b))
    :effect (and (HandEmpty) (Covers ?b ?t) (not (Holding ?b)))))
