# `egoactor bench` as a Kubernetes Indexed Job: pod i of `completions` runs shard i
# (`--shard auto` reads JOB_COMPLETION_INDEX and EGO_SHARDS) into /data/shard-i; the
# merge Job (below) joins them once every shard has succeeded. Change `completions`,
# `parallelism` and EGO_SHARDS together; the image must hold the egoactor binary;
# /data is a volume every pod shares (ReadWriteMany).
#   kubectl apply -f deploy/k8s/bench-indexed-job.yaml
#   kubectl wait --for=condition=complete job/egoactor-bench --timeout=2h
#   kubectl create -f deploy/k8s/bench-merge-job.yaml
apiVersion: batch/v1
kind: Job
metadata:
  name: egoactor-bench
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimitPerIndex: 1
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: bench
          image: egoactor:latest
          env:
            - name: EGO_SHARDS
              value: "4"
          command: ["sh", "-c"]
          args:
            - exec egoactor bench --suite all --policy oracle --shard auto --out "/data/shard-${JOB_COMPLETION_INDEX}"
          resources:
            requests:
              cpu: "4"
              memory: 4Gi
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: egoactor-bench-data
