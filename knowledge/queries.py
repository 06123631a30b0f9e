"""Named SPARQL queries of knowexec (constants, so benchmarks can time them as they run).

Every query declares its prefixes and reads named graphs explicitly (``GRAPH ?g``), so it
runs unchanged on the embedded store, rdflib and any SPARQL 1.1 endpoint whatever its
default-graph setting. Variables a query expects bound (e.g. ``?segment``) are in its
SELECT projection (pyoxigraph's ``substitutions=`` requires that).
"""
from __future__ import annotations

PREFIXES: dict[str, str] = {
    "kx": "https://w3id.org/knowexec#",
    "SOMA": "http://www.ease-crc.org/ont/SOMA.owl#",
    "dul": "http://www.ontologydesignpatterns.org/ont/dul/DUL.owl#",
    "rdf": "http://www.w3.org/1999/02/22-rdf-syntax-ns#",
    "rdfs": "http://www.w3.org/2000/01/rdf-schema#",
    "owl": "http://www.w3.org/2002/07/owl#",
    "xsd": "http://www.w3.org/2001/XMLSchema#",
}

PROLOGUE = "".join(f"PREFIX {k}: <{v}>\n" for k, v in PREFIXES.items())

#: Prefixes a user query may use undeclared (when it has no PREFIX/BASE of its own):
#: the above plus ``soma:`` as an alias of ``SOMA:`` (the rdflib backend knows only ``SOMA:``).
USER_PREFIXES: dict[str, str] = {**PREFIXES, "soma": PREFIXES["SOMA"]}
USER_PROLOGUE = "".join(f"PREFIX {k}: <{v}>\n" for k, v in USER_PREFIXES.items())

#: Names of all tasks. -> ?task ?name
TASK_NAMES = PROLOGUE + """SELECT ?task ?name WHERE {
  GRAPH ?g { ?task a kx:Task ; kx:name ?name }
} ORDER BY ?name"""

#: The graph(s) holding a task's type triple. Bind ?task. -> ?task ?g
TASK_GRAPH = PROLOGUE + """SELECT ?task ?g WHERE {
  GRAPH ?g { ?task a kx:Task }
}"""

#: The graph(s) defining a task or object (bind ?spec, or leave it unbound for all) with
#: the source file each graph was loaded from. -> ?spec ?g ?source
SPEC_GRAPH = PROLOGUE + """SELECT ?spec ?g ?source WHERE {
  GRAPH ?g { ?spec a ?type . OPTIONAL { ?g kx:sourceFile ?source } }
  FILTER(?type IN (kx:Task, kx:Drawer, kx:Tray, kx:Dough, kx:RigidObject))
}"""

#: Every top-level spec: tasks and objects (with their names, if they have one), segments
#: loaded on their own (with their ids), each with its graph and that graph's source file.
#: -> ?spec ?kind ?name ?id ?g ?source
CATALOG = PROLOGUE + """SELECT ?spec ?kind ?name ?id ?g ?source WHERE {
  { GRAPH ?g { ?spec a kx:Task . OPTIONAL { ?spec kx:name ?name } } BIND("task" AS ?kind) }
  UNION { GRAPH ?g { ?spec a ?type . OPTIONAL { ?spec kx:name ?name } }
          FILTER(?type IN (kx:Drawer, kx:Tray, kx:Dough, kx:RigidObject)) BIND("object" AS ?kind) }
  UNION { GRAPH ?g { ?spec a kx:Segment ; kx:segmentId ?id . FILTER NOT EXISTS { ?task kx:hasSegment ?spec } }
          BIND("segment" AS ?kind) }
  OPTIONAL { GRAPH ?g { ?g kx:sourceFile ?source } }
} ORDER BY ?kind ?name ?id ?g"""

#: Loaded spec files: each graph's source, content hash and whether a SPARQL update edited
#: it. -> ?g ?source ?hash ?edited
DOCUMENTS = PROLOGUE + """SELECT ?g ?source ?hash ?edited WHERE {
  GRAPH ?g { ?g a kx:SpecDocument .
    OPTIONAL { ?g kx:sourceFile ?source } OPTIONAL { ?g kx:contentHash ?hash }
    OPTIONAL { ?g kx:editedAt ?edited } }
}"""

#: Every triple of one named graph. Bind ?g. -> ?g ?s ?p ?o
GRAPH_TRIPLES = """SELECT ?g ?s ?p ?o WHERE { GRAPH ?g { ?s ?p ?o } }"""

#: The triples of one spec and its parts (subjects ?root or below ?prefix) in one graph.
#: Bind ?g, ?root and ?prefix. -> ?g ?root ?prefix ?s ?p ?o
SPEC_TRIPLES_IN_GRAPH = """SELECT ?g ?root ?prefix ?s ?p ?o WHERE {
  GRAPH ?g { ?s ?p ?o } FILTER(?s = ?root || STRSTARTS(STR(?s), ?prefix))
}"""

#: The episode recorded for a run folder. Bind ?run. -> ?run ?episode
EPISODE_OF_RUN = PROLOGUE + """SELECT ?run ?episode WHERE {
  GRAPH ?g { ?episode a SOMA:Episode ; kx:runFolder ?run }
}"""

#: One-triple lookup: the stop condition of a segment. Bind ?segment. -> ?segment ?condition
SEGMENT_STOP_CONDITION = PROLOGUE + """SELECT ?segment ?condition WHERE {
  GRAPH ?g { ?segment kx:stopCondition ?condition }
}"""

#: The threshold of a segment (one triple). Bind ?segment. -> ?segment ?threshold
SEGMENT_THRESHOLD = PROLOGUE + """SELECT ?segment ?threshold WHERE {
  GRAPH ?g { ?segment kx:threshold ?threshold }
}"""

#: Every triple of a spec and its parts (subjects ?root or below ?prefix = ?root + "/"),
#: in the named graphs and the default graph. Bind ?root and ?prefix. -> ?root ?prefix ?s ?p ?o
SPEC_TRIPLES = PROLOGUE + """SELECT ?root ?prefix ?s ?p ?o WHERE {
  { GRAPH ?g { ?s ?p ?o } } UNION { ?s ?p ?o }
  FILTER(?s = ?root || STRSTARTS(STR(?s), ?prefix))
}"""

#: Rows for `kb list` tasks.
TASKS = PROLOGUE + """SELECT ?task ?name ?objects ?sequence ?source ?g (COUNT(DISTINCT ?seg) AS ?segments) WHERE {
  GRAPH ?g {
    ?task a kx:Task ; kx:name ?name ; kx:objectsOfInterest ?objects ; kx:hasWorkflow ?wf .
    OPTIONAL { ?wf kx:sequence ?sequence }
    OPTIONAL { ?task kx:sourceFile ?source }
    OPTIONAL { ?task kx:hasSegment ?seg }
  }
} GROUP BY ?task ?name ?objects ?sequence ?source ?g ORDER BY ?name"""

#: Rows for `kb list` segments (in tasks or on their own): one row per segment and model
#: (?mindex, ?mtype unbound for a segment without models).
SEGMENTS = PROLOGUE + """SELECT ?segment ?taskname ?tindex ?id ?object ?primitive ?source ?mindex ?mtype ?g WHERE {
  GRAPH ?g {
    ?segment a kx:Segment ; kx:segmentId ?id ; kx:objectName ?object .
    OPTIONAL { ?task kx:hasSegment ?segment ; kx:name ?taskname . ?segment kx:index ?tindex }
    OPTIONAL { ?segment kx:primitive ?primitive }
    OPTIONAL { ?segment kx:sourceFile ?source }
    OPTIONAL { ?segment kx:hasModel ?m . ?m kx:index ?mindex ; kx:modelType ?mtype }
  }
} ORDER BY ?taskname ?tindex ?source ?id ?segment ?mindex"""

#: Rows for `kb list` objects.
OBJECTS = PROLOGUE + """SELECT ?obj ?name ?type ?mass ?source ?g WHERE {
  GRAPH ?g {
    ?obj a ?type ; kx:name ?name .
    OPTIONAL { ?obj kx:mass ?mass }
    OPTIONAL { ?obj kx:sourceFile ?source }
  }
  FILTER(?type IN (kx:Drawer, kx:Tray, kx:Dough, kx:RigidObject))
} ORDER BY ?name"""

#: Rows for `kb list` models: one row per model file.
MODELS = PROLOGUE + """SELECT ?segment ?taskname ?id ?mindex ?modeltype ?findex ?file ?path ?format ?gmmtype ?dt
       ?intype ?indims ?outtype ?outdims ?g WHERE {
  GRAPH ?g {
    ?segment kx:segmentId ?id ; kx:hasModel ?m .
    ?m kx:index ?mindex ; kx:modelType ?modeltype ; kx:hasModelFile ?f .
    ?f kx:index ?findex ; kx:fileName ?file ; SOMA:hasFilePath ?path ;
       kx:hasInput ?in ; kx:hasOutput ?out .
    ?in kx:ioType ?intype ; kx:dims ?indims .
    ?out kx:ioType ?outtype ; kx:dims ?outdims .
    OPTIONAL { ?f SOMA:hasDataFormat ?format }
    OPTIONAL { ?f kx:gmmType ?gmmtype }
    OPTIONAL { ?f kx:dt ?dt }
    OPTIONAL { ?task kx:hasSegment ?segment ; kx:name ?taskname }
  }
} ORDER BY ?taskname ?id ?segment ?mindex ?findex"""

#: Episodes (runs), newest first; bind ?taskname to filter. -> see KnowledgeBase.episodes
EPISODES = PROLOGUE + """SELECT ?episode ?taskname ?outcome ?state ?started ?ended ?run ?summary ?g WHERE {
  GRAPH ?g {
    ?episode a SOMA:Episode ; kx:taskName ?taskname ; kx:outcome ?outcome ;
             kx:startedAt ?started .
    OPTIONAL { ?episode SOMA:hasExecutionState ?state }
    OPTIONAL { ?episode kx:endedAt ?ended }
    OPTIONAL { ?episode kx:runFolder ?run }
    OPTIONAL { ?episode kx:summary ?summary }
  }
} ORDER BY DESC(?started) ?episode"""

#: Named graphs that hold at least one triple. -> ?g
NAMED_GRAPHS = """SELECT DISTINCT ?g WHERE { GRAPH ?g { ?s ?p ?o } }"""

#: Whether a named graph holds anything. Bind ?g (ASK).
GRAPH_EXISTS = """ASK { GRAPH ?g { ?s ?p ?o } }"""

#: The hash of the ontology file stored in the ontology graph. -> ?hash
ONTOLOGY_HASH = PROLOGUE + """SELECT ?hash WHERE {
  GRAPH <https://w3id.org/knowexec/kb/graph/ontology> {
    <https://w3id.org/knowexec/kb/graph/ontology> kx:contentHash ?hash }
}"""

#: Is there any task at all? (ASK)
ANY_TASK = PROLOGUE + """ASK { GRAPH ?g { ?t a kx:Task } }"""

#: Is there any task, segment or object? (ASK)
ANY_SPEC = PROLOGUE + """ASK { GRAPH ?g { ?s a ?type }
  FILTER(?type IN (kx:Task, kx:Segment, kx:Drawer, kx:Tray, kx:Dough, kx:RigidObject)) }"""
