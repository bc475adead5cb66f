; The fixed ANCHOR domain (paper Sec. III-A.3). Problems never change it: the language model
; writes only objects and goals, and :init always comes from the symbolic state S_t.
; The robot is the domain constant `robot` (type `agent`). Action effects are planner-side
; predictions only; the next cycle re-derives the truth from sensors.
; Costs (total-cost) model effort: a search is dearer than a base motion, which is dearer than an
; arm motion, so LAMA's anytime iterations prefer plans that search and drive less.
(define (domain anchor)
  (:requirements :strips :typing :equality :conditional-effects :universal-preconditions
                 :action-costs)
  (:types agent thing - object
          item container - thing)
  (:constants robot - agent)
  (:predicates (found ?o - thing)
               (near ?r - agent ?o - thing)
               (aligned ?r - agent ?o - thing)
               (holding ?r - agent ?o - item)
               (handempty ?r - agent)
               (in ?o - item ?c - container))
  (:functions (total-cost) - number)

  ; Semantic search: afterwards the object has a stable anchor.
  (:action obj_find
    :parameters (?o - thing)
    :precondition (and)
    :effect (and (found ?o)
                 (increase (total-cost) 4)))

  ; Drive to and refine the base pose for a found object. The base moves, so the robot is no
  ; longer near or aligned with any other object. aligned => near holds after every action.
  (:action align
    :parameters (?o - thing)
    :precondition (found ?o)
    :effect (and (near robot ?o)
                 (aligned robot ?o)
                 (forall (?x - thing)
                   (when (not (= ?x ?o))
                     (and (not (near robot ?x)) (not (aligned robot ?x)))))
                 (increase (total-cost) 3)))

  ; Pick an item up from wherever it is, including out of a container.
  (:action grasp
    :parameters (?o - item)
    :precondition (and (aligned robot ?o) (handempty robot))
    :effect (and (holding robot ?o)
                 (not (handempty robot))
                 (forall (?c - container) (not (in ?o ?c)))
                 (increase (total-cost) 2)))

  ; Release the held item into a container the robot is aligned with.
  (:action place
    :parameters (?o - item ?c - container)
    :precondition (and (holding robot ?o) (aligned robot ?c))
    :effect (and (in ?o ?c)
                 (handempty robot)
                 (not (holding robot ?o))
                 (increase (total-cost) 2))))
