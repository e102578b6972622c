# Joins the shards of deploy/k8s/bench-indexed-job.yaml (EGO_SHARDS of them) into
# /data/merged. Create it after the indexed Job completed.
apiVersion: batch/v1
kind: Job
metadata:
  name: egoactor-bench-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: egoactor:latest
          env:
            - name: EGO_SHARDS
              value: "4"
          command: ["sh", "-c"]
          args:
            - >-
              dirs=""; i=0;
              while [ "$i" -lt "$EGO_SHARDS" ]; do dirs="$dirs /data/shard-$i"; i=$((i + 1)); done;
              exec egoactor bench merge $dirs --out /data/merged
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: egoactor-bench-data
