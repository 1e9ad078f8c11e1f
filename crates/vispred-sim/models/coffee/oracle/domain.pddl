; Coffee, oracle model (docs/environments.md §5 "Oracle NSRTs"), with the reference's bookkeeping predicates:
; the above-cup predicates are degenerate in the true state (whenever the jug is held it counts
; as above every cup) but work open-loop from an initial state where the jug is not held.
; PickJugFromMachine and TurnMachineOn name the jug although their skills do not take it.
(define (domain coffee)
  (:requirements :strips :typing)
  (:types robot table coffee_machine jug cup)
  (:predicates
    (CupFilled ?c - cup)
    (JugFilled ?j - jug)
    (Holding ?r - robot ?j - jug)
    (HandEmpty ?r - robot)
    (JugInMachine ?j - jug ?m - coffee_machine)
    (OnTable ?j - jug)
    (MachineOn ?m - coffee_machine)
    (JugPickable ?j - jug)
    (Twisting ?r - robot ?j - jug)
    (PressingButton ?r - robot ?m - coffee_machine)
    (RobotAboveCup ?r - robot ?c - cup)
    (JugAboveCup ?j - jug ?c - cup)
    (NotAboveCup ?r - robot ?j - jug)
    (NotSameCup ?c - cup ?o - cup))

  ;; vispred: skill Twist ?r ?j
  (:action Twist
    :parameters (?r - robot ?j - jug)
    :precondition (and (OnTable ?j) (HandEmpty ?r))
    :effect (and (JugPickable ?j)))

  ;; vispred: skill PickJug ?r ?j
  (:action PickJugFromTable
    :parameters (?r - robot ?j - jug)
    :precondition (and (OnTable ?j) (HandEmpty ?r) (JugPickable ?j))
    :effect (and (Holding ?r ?j) (not (OnTable ?j)) (not (HandEmpty ?r))))

  ;; vispred: skill PlaceJugInMachine ?r ?j ?m
  (:action PlaceJugInMachine
    :parameters (?r - robot ?j - jug ?m - coffee_machine)
    :precondition (and (Holding ?r ?j))
    :effect (and (HandEmpty ?r) (JugInMachine ?j ?m) (not (Holding ?r ?j))))

  ;; vispred: skill TurnMachineOn ?r ?m
  (:action TurnMachineOn
    :parameters (?r - robot ?j - jug ?m - coffee_machine)
    :precondition (and (HandEmpty ?r) (JugInMachine ?j ?m))
    :effect (and (JugFilled ?j) (MachineOn ?m) (PressingButton ?r ?m)))

  ;; vispred: skill PickJug ?r ?j
  (:action PickJugFromMachine
    :parameters (?r - robot ?j - jug ?m - coffee_machine)
    :precondition (and (HandEmpty ?r) (JugInMachine ?j ?m) (PressingButton ?r ?m))
    :effect (and (Holding ?r ?j) (not (HandEmpty ?r)) (not (JugInMachine ?j ?m)) (not (PressingButton ?r ?m))))

  ;; vispred: skill Pour ?r ?j ?c
  (:action PourFromNowhere
    :parameters (?r - robot ?j - jug ?c - cup)
    :precondition (and (Holding ?r ?j) (NotAboveCup ?r ?j) (JugFilled ?j))
    :effect (and (JugAboveCup ?j ?c) (RobotAboveCup ?r ?c) (CupFilled ?c) (not (NotAboveCup ?r ?j))))

  ;; vispred: skill Pour ?r ?j ?c
  (:action PourFromOtherCup
    :parameters (?r - robot ?j - jug ?c - cup ?o - cup)
    :precondition (and (Holding ?r ?j) (JugAboveCup ?j ?o) (RobotAboveCup ?r ?o) (NotSameCup ?c ?o) (JugFilled ?j))
    :effect (and (JugAboveCup ?j ?c) (RobotAboveCup ?r ?c) (CupFilled ?c)
                 (not (JugAboveCup ?j ?o)) (not (RobotAboveCup ?r ?o)))))
