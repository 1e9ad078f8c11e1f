; Four blocks: a tower of three on plate1, one block on plate3. Balancing them needs a
; tower of two on each plate before the machine can be turned on.
(define (problem balance-4)
  (:domain balance-example)
  (:objects block7 block8 block9 block10 - block plate1 plate3 - plate robot1 - robot machine6 - machine)
  (:init
    (DirectlyOnPlate block7 plate1) (DirectlyOn block8 block7) (DirectlyOn block9 block8)
    (DirectlyOnPlate block10 plate3)
    (GripperOpen robot1))
  (:goal (MachineOn machine6)))
