; Balance, the paper's initial model Ψ0/Ω0 (continual setting from Blocks-style abstractions):
; the oracle's primitive predicates, no OnPlate or Balanced, and TurnMachineOn without
; preconditions as the paper lists it (mechanical filtering of the oracle would keep
; GripperOpen). The learner must invent OnPlate and a count comparison like Balanced.
(define (domain balance-initial)
  (:requirements :strips :typing)
  (:types robot plate machine block)
  (:predicates
    (DirectlyOn ?b - block ?o - block)
    (DirectlyOnPlate ?b - block ?p - plate)
    (ClearPlate ?p - plate)
    (GripperOpen ?r - robot)
    (Holding ?b - block)
    (Clear ?b - block)
    (MachineOn ?m - machine))

  ;; vispred: skill Pick ?r ?b
  (:action PickFromTable
    :parameters (?b - block ?r - robot ?p - plate)
    :precondition (and (Clear ?b) (DirectlyOnPlate ?b ?p) (GripperOpen ?r))
    :effect (and (Holding ?b) (not (Clear ?b)) (not (DirectlyOnPlate ?b ?p)) (not (GripperOpen ?r))))

  ;; vispred: skill PutOnPlate ?r ?p
  (:action PutOnPlate
    :parameters (?b - block ?r - robot ?p - plate)
    :precondition (and (ClearPlate ?p) (Holding ?b))
    :effect (and (Clear ?b) (DirectlyOnPlate ?b ?p) (GripperOpen ?r) (not (ClearPlate ?p)) (not (Holding ?b))))

  ;; vispred: skill Stack ?r ?o
  (:action Stack
    :parameters (?b - block ?o - block ?r - robot)
    :precondition (and (Clear ?o) (Holding ?b))
    :effect (and (Clear ?b) (DirectlyOn ?b ?o) (GripperOpen ?r) (not (Clear ?o)) (not (Holding ?b))))

  ;; vispred: skill Pick ?r ?b
  (:action Unstack
    :parameters (?b - block ?o - block ?r - robot)
    :precondition (and (Clear ?b) (DirectlyOn ?b ?o) (GripperOpen ?r))
    :effect (and (Clear ?o) (Holding ?b) (not (Clear ?b)) (not (DirectlyOn ?b ?o)) (not (GripperOpen ?r))))

  ;; vispred: skill TurnMachineOn ?r ?p ?q
  (:action TurnMachineOn
    :parameters (?r - robot ?m - machine ?p - plate ?q - plate)
    :precondition ()
    :effect (and (MachineOn ?m))))
