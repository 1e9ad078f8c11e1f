; Coffee, the paper's initial model Ψ0/Ω0: the goal predicate CupFilled plus JugFilled (given
; because the VLM could not judge it, a kept quirk), and the five operators the paper lists.
; Mechanical filtering of the oracle would also keep PickJugFromMachine (empty) and
; PourFromOtherCup (adds CupFilled); the paper omits them, and so do we: PickJugFromTable's
; skill also picks from the machine, and PourFromNowhere's skill pours into any cup.
(define (domain coffee-initial)
  (:requirements :strips :typing)
  (:types robot table coffee_machine jug cup)
  (:predicates
    (CupFilled ?c - cup)
    (JugFilled ?j - jug))

  ;; vispred: skill PickJug ?r ?j
  (:action PickJugFromTable
    :parameters (?r - robot ?j - jug)
    :precondition ()
    :effect (and))

  ;; vispred: skill PlaceJugInMachine ?r ?j ?m
  (:action PlaceJugInMachine
    :parameters (?r - robot ?j - jug ?m - coffee_machine)
    :precondition ()
    :effect (and))

  ;; vispred: skill Pour ?r ?j ?c
  (:action PourFromNowhere
    :parameters (?r - robot ?j - jug ?c - cup)
    :precondition ()
    :effect (and (CupFilled ?c)))

  ;; vispred: skill TurnMachineOn ?r ?m
  (:action TurnMachineOn
    :parameters (?r - robot ?j - jug ?m - coffee_machine)
    :precondition ()
    :effect (and (JugFilled ?j)))

  ;; vispred: skill Twist ?r ?j
  (:action Twist
    :parameters (?r - robot ?j - jug)
    :precondition ()
    :effect (and)))
