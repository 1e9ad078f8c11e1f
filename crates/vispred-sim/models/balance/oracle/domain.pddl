; Balance, oracle model (docs/environments.md §6 "Oracle NSRTs"): Clear and ClearPlate are primitive with
; effects, as in the reference; OnPlate (transitive closure) and Balanced (equal block counts
; on two different plates) are derived, Balanced with vispred's `count`. MachineOn takes only
; the machine, as the paper writes it (the reference also passes the robot).
(define (domain balance)
  (:requirements :strips :typing :negative-preconditions :equality :derived-predicates)
  (:types robot plate machine block)
  (:predicates
    (DirectlyOn ?b - block ?o - block)
    (DirectlyOnPlate ?b - block ?p - plate)
    (ClearPlate ?p - plate)
    (GripperOpen ?r - robot)
    (Holding ?b - block)
    (Clear ?b - block)
    (MachineOn ?m - machine))

  (:derived (OnPlate ?b - block ?p - plate)
    (or (DirectlyOnPlate ?b ?p)
        (exists (?c - block) (and (DirectlyOn ?b ?c) (OnPlate ?c ?p)))))
  (:derived (Balanced ?p - plate ?q - plate)
    (and (not (= ?p ?q))
         (= (count (?b - block) (OnPlate ?b ?p)) (count (?b - block) (OnPlate ?b ?q)))))

  ;; vispred: skill Pick ?r ?b
  (:action PickFromTable
    :parameters (?b - block ?r - robot ?p - plate)
    :precondition (and (DirectlyOnPlate ?b ?p) (Clear ?b) (GripperOpen ?r))
    :effect (and (Holding ?b) (not (DirectlyOnPlate ?b ?p)) (not (Clear ?b)) (not (GripperOpen ?r))))

  ;; vispred: skill Pick ?r ?b
  (:action Unstack
    :parameters (?b - block ?o - block ?r - robot)
    :precondition (and (DirectlyOn ?b ?o) (Clear ?b) (GripperOpen ?r))
    :effect (and (Holding ?b) (Clear ?o) (not (DirectlyOn ?b ?o)) (not (Clear ?b)) (not (GripperOpen ?r))))

  ;; vispred: skill Stack ?r ?o
  (:action Stack
    :parameters (?b - block ?o - block ?r - robot)
    :precondition (and (Holding ?b) (Clear ?o))
    :effect (and (DirectlyOn ?b ?o) (Clear ?b) (GripperOpen ?r) (not (Holding ?b)) (not (Clear ?o))))

  ;; vispred: skill PutOnPlate ?r ?p
  (:action PutOnPlate
    :parameters (?b - block ?r - robot ?p - plate)
    :precondition (and (Holding ?b) (ClearPlate ?p))
    :effect (and (DirectlyOnPlate ?b ?p) (Clear ?b) (GripperOpen ?r) (not (Holding ?b)) (not (ClearPlate ?p))))

  ;; vispred: skill TurnMachineOn ?r ?p ?q
  (:action TurnMachineOn
    :parameters (?r - robot ?m - machine ?p - plate ?q - plate)
    :precondition (and (Balanced ?p ?q) (GripperOpen ?r))
    :effect (and (MachineOn ?m))))
