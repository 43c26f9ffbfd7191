# One gridleap batch job as a Kubernetes Indexed Job: pod K of N (completions) renders frames
# i = K (mod N) into a shared volume (K = JOB_COMPLETION_INDEX, N = completions). A retried pod
# runs with --resume, so it skips the frames it (or an earlier try) finished. The downward API
# does not expose `completions`, so SHARDS below must be kept equal to it.
#
#   kubectl create configmap gridleap-job --from-file=job.json
#   kubectl apply -f deploy/k8s/gridleap-batch-job.yaml
apiVersion: batch/v1
kind: Job
metadata:
  name: gridleap-batch
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimitPerIndex: 3   # Kubernetes >= 1.28; drop on older clusters (backoffLimit applies)
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: gridleap
          image: gridleap:latest
          command: ["/bin/sh", "-c"]
          args:
            - exec gridleap batch /job/job.json -o /out --shard "${JOB_COMPLETION_INDEX}/${SHARDS}" --resume
          env:
            - name: SHARDS
              value: "4"   # = spec.completions
          resources:
            requests: {cpu: "4", memory: 4Gi}
            limits: {memory: 8Gi}
          volumeMounts:
            - {name: job, mountPath: /job, readOnly: true}
            - {name: out, mountPath: /out}
            - {name: data, mountPath: /data, readOnly: true}
      volumes:
        - name: job
          configMap: {name: gridleap-job}
        - name: out
          persistentVolumeClaim: {claimName: gridleap-frames}   # ReadWriteMany (NFS, CephFS)
        - name: data
          persistentVolumeClaim: {claimName: gridleap-stores}
