; Blocks in PyBullet, oracle model: the reference's ground-truth NSRTs (its Oracle config,
; Clear derived from On), the same as vispred's kinematic Blocks' (the features and the
; vocabulary are the same). PutOnTable's spot comes from the skill's sampler.
(define (domain blocks)
  (:requirements :strips :typing :negative-preconditions :derived-predicates)
  (:types robot table block)
  (:predicates
    (On ?b - block ?o - block)
    (OnTable ?b - block)
    (GripperOpen ?r - robot)
    (Holding ?b - block))

  (:derived (Clear ?b - block)
    (not (exists (?x - block) (On ?x ?b))))

  ;; vispred: skill Pick ?r ?b
  (:action PickFromTable
    :parameters (?b - block ?r - robot)
    :precondition (and (OnTable ?b) (Clear ?b) (GripperOpen ?r))
    :effect (and (Holding ?b) (not (OnTable ?b)) (not (GripperOpen ?r))))

  ;; vispred: skill Pick ?r ?b
  (:action Unstack
    :parameters (?b - block ?o - block ?r - robot)
    :precondition (and (On ?b ?o) (Clear ?b) (GripperOpen ?r))
    :effect (and (Holding ?b) (not (On ?b ?o)) (not (GripperOpen ?r))))

  ;; vispred: skill Stack ?r ?o
  (:action Stack
    :parameters (?b - block ?o - block ?r - robot)
    :precondition (and (Holding ?b) (Clear ?o))
    :effect (and (On ?b ?o) (GripperOpen ?r) (not (Holding ?b))))

  ;; vispred: skill PutOnTable ?r
  (:action PutOnTable
    :parameters (?b - block ?r - robot)
    :precondition (and (Holding ?b))
    :effect (and (OnTable ?b) (GripperOpen ?r) (not (Holding ?b)))))
