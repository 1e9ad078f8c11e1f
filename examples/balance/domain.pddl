; A Balance-style world written in vispred's model language: the derived predicates are the
; ones the paper's learner invents (OnPlate by transitive closure, Balanced by comparing
; counts), and the skills are the paper's Pick / Stack / PutOnPlate / TurnMachineOn.
; `count` is vispred's extension to PDDL's :derived-predicates.
(define (domain balance-example)
  (:requirements :strips :typing :negative-preconditions :equality :derived-predicates)
  (:types block plate robot machine)
  (:predicates
    (DirectlyOn ?b - block ?c - block)
    (DirectlyOnPlate ?b - block ?p - plate)
    (Holding ?b - block)
    (GripperOpen ?r - robot)
    (MachineOn ?m - machine))
  (:derived (Clear ?b - block)
    (and (not (Holding ?b)) (not (exists (?c - block) (DirectlyOn ?c ?b)))))
  (:derived (ClearPlate ?p - plate) (not (exists (?b - block) (DirectlyOnPlate ?b ?p))))
  (:derived (OnPlate ?b - block ?p - plate)
    (or (DirectlyOnPlate ?b ?p)
        (exists (?c - block) (and (DirectlyOn ?b ?c) (OnPlate ?c ?p)))))
  (:derived (Balanced ?p - plate ?q - plate)
    (and (not (= ?p ?q))
         (= (count (?b - block) (OnPlate ?b ?p)) (count (?b - block) (OnPlate ?b ?q)))))

  ;; vispred: skill Pick ?r ?b
  (:action PickFromPlate
    :parameters (?b - block ?r - robot ?p - plate)
    :precondition (and (DirectlyOnPlate ?b ?p) (Clear ?b) (GripperOpen ?r))
    :effect (and (Holding ?b) (not (DirectlyOnPlate ?b ?p)) (not (GripperOpen ?r))))
  ;; vispred: skill Pick ?r ?b
  (:action Unstack
    :parameters (?b - block ?c - block ?r - robot)
    :precondition (and (DirectlyOn ?b ?c) (Clear ?b) (GripperOpen ?r))
    :effect (and (Holding ?b) (not (DirectlyOn ?b ?c)) (not (GripperOpen ?r))))
  ;; vispred: skill Stack ?r ?c
  (:action Stack
    :parameters (?b - block ?c - block ?r - robot)
    :precondition (and (Holding ?b) (Clear ?c) (not (= ?b ?c)))
    :effect (and (DirectlyOn ?b ?c) (GripperOpen ?r) (not (Holding ?b))))
  ;; vispred: skill PutOnPlate ?r ?p
  (:action PutOnPlate
    :parameters (?b - block ?r - robot ?p - plate)
    :precondition (and (Holding ?b) (ClearPlate ?p))
    :effect (and (DirectlyOnPlate ?b ?p) (GripperOpen ?r) (not (Holding ?b))))
  ;; vispred: skill TurnMachineOn ?r ?p ?q
  (:action TurnMachineOn
    :parameters (?r - robot ?m - machine ?p - plate ?q - plate)
    :precondition (and (Balanced ?p ?q) (GripperOpen ?r))
    :effect (and (MachineOn ?m))))
