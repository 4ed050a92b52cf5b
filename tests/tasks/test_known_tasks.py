"""The task names a spec's (:task ...) may give: kb/tasks.ttl's tasks, read with rdflib."""

from __future__ import annotations

from rdflib import RDF, Graph

from affordkb.kb.namespace import AKB
from affordkb.paths import root
from affordkb.tasks.bddl import known_tasks, parse_bddl


def test_known_tasks_are_the_tasks_kb_tasks_ttl_describes():
    tasks = known_tasks()
    assert tasks["cuttingtask"] == "CuttingTask" and tasks["pickandplacetask"] == "PickAndPlaceTask"
    assert all(k == v.lower() for k, v in tasks.items()) and list(tasks.values()) == sorted(tasks.values())
    # Each is one of the ontology's task individuals, and each of those has its knowledge in kb/tasks.ttl.
    onto = Graph().parse(root() / "ontology" / "affordkb.ttl", format="turtle")
    assert set(tasks.values()) == {str(t)[len(str(AKB)):] for t in onto.subjects(RDF.type, AKB.Task)}


def test_a_spec_names_its_task_in_any_case():
    spec = parse_bddl("""(define (problem t) (:domain robosuite) (:task cuttingTASK)
      (:fixtures main_table - table) (:objects knife_1 - knife) (:obj_of_interest knife_1)
      (:init (On knife_1 main_table)) (:goal (On knife_1 main_table)))""")
    assert spec.task == "CuttingTask"
